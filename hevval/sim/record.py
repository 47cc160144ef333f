"""The speed-tracking statistics of a step (the loop itself writes the recorded channels,
:data:`hevval.sim.layout.RECORD`)."""

from __future__ import annotations

from hevval.sim._jit import component
from hevval.sim.layout import S_ERR_MAX, S_ERR_MAX_ALL, S_ERR_N, S_ERR_SQ_SUM, S_ERR_SQ_SUM_ALL


@component
def track(S, e_kmh, judged):
    """Add a step's speed-tracking error ``e_kmh`` [km/h] to the all-sample statistics, and to
    the judged ones when ``judged`` (outside shifts, their catch-up and full accelerator)."""
    S[S_ERR_SQ_SUM_ALL] += e_kmh * e_kmh
    S[S_ERR_MAX_ALL] = max(S[S_ERR_MAX_ALL], e_kmh)
    if judged:
        S[S_ERR_SQ_SUM] += e_kmh * e_kmh
        S[S_ERR_N] += 1.0
        S[S_ERR_MAX] = max(S[S_ERR_MAX], e_kmh)
