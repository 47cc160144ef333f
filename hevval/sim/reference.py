"""The cycle as the driver reads it, at every simulation step.

Kept apart from the compiled driver (:mod:`hevval.sim.driver`) because it is
plain numpy: a process that runs the ahead-of-time compiled loop
(:mod:`hevval.sim.aot`) never imports numba.
"""

from __future__ import annotations

import numpy as np


def reference(t_cycle, v_cycle, dt: float, n_steps: int, preview: float, smoothing: float = 1.0):
    """The cycle at every step: (V_cycle, V_ref, a_ff), speeds [m/s], acceleration [m/s^2].

    V_cycle is the cycle linearly interpolated (what tracking is judged
    against).  A driver reads the trace ahead and does not jerk at its 1 Hz
    corners, so the speed it aims at, V_ref, is the cycle smoothed by two
    passes of a centred moving average of ``smoothing`` seconds (a triangular
    kernel): a corner of the trace, an acceleration step Δa, becomes a ramp
    of the acceleration with jerk at most Δa/``smoothing``, and V_ref never
    goes below zero.  a_ff is dV_ref/dt read ``preview`` seconds ahead.
    """
    t = np.arange(n_steps) * dt
    v_cyc = np.interp(t, t_cycle, v_cycle)
    width = max(int(round(smoothing / dt)), 1)
    v_ref = v_cyc
    if width > 1:
        for _ in range(2):
            v_ref = moving_average(v_ref, width)
    v_ref = np.maximum(v_ref, 0.0)
    a_ref = np.gradient(v_ref, dt) if n_steps > 1 else np.zeros(n_steps)
    a_ff = np.interp(np.minimum(t + preview, t[-1]), t, a_ref)
    return np.ascontiguousarray(v_cyc), np.ascontiguousarray(v_ref), np.ascontiguousarray(a_ff)


def moving_average(x: np.ndarray, width: int) -> np.ndarray:
    """Centred moving average of ``width`` samples, edge-padded so the trace keeps its start
    and end values: sample i averages x[i - width//2 .. i + (width-1)//2] (the window of
    ``np.convolve(x, ones(width)/width, "same")``), by a running sum in O(n) rather than
    O(n width).  The sum runs on the deviations from the first value, which keeps its
    rounding at the level of the trace's variation rather than of its total."""
    x = np.asarray(x, dtype=float)
    n = x.size
    base = x[0]
    padded = np.concatenate([np.zeros(width), x - base, np.full(width, x[-1] - base)])
    c = np.concatenate([[0.0], np.cumsum(padded)])
    i = np.arange(width, width + n)
    lo, hi = i - width // 2, i + (width - 1) // 2
    return (c[hi + 1] - c[lo]) / width + base
