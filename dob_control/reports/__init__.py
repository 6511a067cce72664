"""
Plots, Markdown and results of the offline analysis and of recorded step experiments.

May import: `common`, `control`, `recording`.
"""
