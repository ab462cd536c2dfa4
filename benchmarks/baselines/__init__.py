"""Baselines pamjax is timed against: the paper's loop in plain Python, and NumPy.

Both are independent re-implementations of eqs 7-11, 14, 19-21 (they do not import pamjax's model
code), checked against `pamjax.total_cost` by `tests/test_baselines.py`.
"""
