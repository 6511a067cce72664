"""
``dob-analyze``: offline analysis of the DOB method and of recorded experiments.

May import: every layer but `ros` and `nodes`.
"""
