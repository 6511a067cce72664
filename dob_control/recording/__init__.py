"""
MCAP recordings that standard ROS 2 tools read, written and read without a graph (§6).

May import: `common`.
"""
