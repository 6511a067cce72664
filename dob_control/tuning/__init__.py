"""
Tuning of the DOB from identification recordings (``dob-analyze tune``) and delay margins.

May import: `common`, `control`, `recording`, `identification`, `reports`, `controller`.
"""
