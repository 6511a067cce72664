"""
What the node executables share on rclpy: start-up, signals, hot path, CDR, parameters.

May import: `common`.
"""
