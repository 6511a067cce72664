"""
The control mathematics of docs/reference.md §1-§2, ROS-free.

The plant, the nominal models and Q-filter, the DOB, the closed and sampled loops, the
zero-order hold, robust stability, step metrics and predictions, and the paper's figures.

May import: `common`.
"""
