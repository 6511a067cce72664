"""
The `dob_controller`'s per-sample core and its rules, ROS-free (docs/reference.md §5.5).

May import: `common`, `control`.
"""
