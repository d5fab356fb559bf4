"""Simulated electro-hydraulic actuator (Phan and Ahn 2022, eq. 1-7) with lumped disturbances
and an internal-leakage fault (eq. 5-6), as a numpy core and an rclpy node.
"""
