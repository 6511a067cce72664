"""
ROS-free pieces every node shares: parameter tables, poses and axes, status levels.

May import: no other layer.
"""
