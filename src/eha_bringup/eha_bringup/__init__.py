"""Bringup, scenarios, in-process engine, MCAP recording, scoring, figures and replay for the
EHA fault-tolerant control reference.
"""
