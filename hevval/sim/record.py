"""What the loop records: the recorded channels of a step (:data:`hevval.sim.layout.RECORD`),
the speed-tracking statistics and the can-not-follow check."""

from __future__ import annotations

from hevval.sim._jit import component
from hevval.sim._records import WatchState, write_row  # noqa: F401  (write_row: generated from the spec)
from hevval.sim.layout import *  # noqa: F403  (index constants)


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


@component
def follow(ws, S, v_cycle, v, judged, shift_done, p):
    """Book a step's tracking error (:func:`track`) and time the lag behind the cycle: returns the
    watch ``ws`` after the step (:class:`~hevval.sim._records.WatchState`: time the vehicle has
    lagged by more than ``follow_error_kmh`` [s], catch-up time left after a shift [s], 5 s from
    the end of a shift, ``shift_done``).  Tracking is judged outside gear shifts and their catch-up (until
    the error is back under 1 km/h) and outside full-accelerator driving (``judged`` False),
    where the error measures the vehicle's power limit, not the model's tracking."""
    e_kmh = abs(v_cycle - v) * 3.6
    after_shift = 5.0 if shift_done else ws.after_shift
    follow_t = ws.follow_t
    track(S, e_kmh, judged and after_shift <= 0.0)
    after_shift -= p.run.dt
    if e_kmh < 1.0:
        after_shift = 0.0
    if (v_cycle - v) * 3.6 > p.run.follow_err:
        follow_t += p.run.dt
    else:
        follow_t = 0.0
    return WatchState(follow_t, after_shift)


@component
def failed(S, k, t, v, v_cycle):
    """Record that the vehicle could not follow the cycle at step ``k`` (time ``t`` [s], speed
    ``v`` against the cycle's ``v_cycle`` [m/s])."""
    S[S_STATUS] = 1.0
    S[S_FAIL_T] = t
    S[S_FAIL_V] = v
    S[S_FAIL_VREF] = v_cycle
    S[S_STEPS_DONE] = k + 1


@component
def finish(S, ke, x, soc, n_steps):
    """Close a completed run: kinetic energy [J], distance [m], SOC and steps done."""
    S[S_KE1] = ke
    S[S_DISTANCE_M] = x
    S[S_SOC_FINAL] = soc
    S[S_STEPS_DONE] = n_steps
