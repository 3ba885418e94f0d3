"""Studies at scale: the grid of a sweep, the vectorized learner, the sweep engine (local
processes or Ray), the results table and the study report.

May import errors, config and learner; pyarrow, matplotlib and Ray inside functions.
"""
