"""Metrics: pure functions of arrays, no I/O.

:mod:`fit` scores a simulated series against a measured one (the paper's
Table 3 statistics); :mod:`gates` turns metrics into pass/fail verdicts.
"""
