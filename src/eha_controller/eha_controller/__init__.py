"""Position loop (NTSMC, eq. 11/15, Remark 3), actor-critic force loop (eq. 31-34) and the
DBC/BSMCDO baselines, as a numpy core and rclpy nodes.
"""
