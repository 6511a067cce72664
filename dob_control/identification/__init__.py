"""
Identification: multisine design, frequency responses, model fit, the offline pipeline (§3).

May import: `common`, `control`, `recording`, `reports`.
"""
