"""
The experiments' protocols, ROS-free: multisine and step runs and their recordings (§3, §4).

May import: `common`, `control`, `recording`, `identification`.
"""
