"""
The ``dob_controller`` and ``identification`` node executables: thin shells over the cores.

May import: every layer but `cli`.
"""
