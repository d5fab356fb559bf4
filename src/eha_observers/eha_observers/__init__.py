"""Nonlinear disturbance observers of Phan and Ahn 2022: mismatched (eq. 13) and matched (eq.
20), as a numpy core and rclpy nodes.
"""
