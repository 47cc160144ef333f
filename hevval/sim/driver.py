"""Driver model: PI speed tracking with feed-forward from the cycle.

The driver asks for a tractive force

    F = m_eff (a_ff + kp e + ki int e) + F_road(V_ref),     e = V_ref - V      [N]

(a_ff: the cycle's acceleration a little ahead, ``preview``), and turns it into
pedals: a positive force into the accelerator (the fraction of the
powertrain's maximum input torque that gives F through the engaged gear), a
negative one into the brake pedal (the fraction of the maximum wheel brake
torque).  The accelerator released while moving is the request for
regenerative braking (paper 3.1.2); what the brake pedal asks beyond the
motor's regeneration goes to the mechanical brake (:mod:`hevval.sim.hcu`).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy", fastmath=True)
def driver_force(err, integ, a_ff, f_road_ref, m_eff, kp, ki):
    """Requested tractive force [N] (positive forward)."""
    return m_eff * (a_ff + kp * err + ki * integ) + f_road_ref


@njit(cache=True, error_model="numpy", fastmath=True)
def pedals(force, wheel_radius, i_total, eta_total, t_max_input, brake_max):
    """(accelerator 0..1, brake 0..1, saturated) for a requested force [N].

    ``i_total`` = i_g i_0 of the gear the force goes through, ``t_max_input``
    the maximum input-shaft torque [N m] (engine full load + motor maximum),
    ``brake_max`` the maximum wheel brake torque [N m].
    """
    if force >= 0.0:
        t_in = force * wheel_radius / (i_total * eta_total)
        acc = t_in / max(t_max_input, 1.0)
        if acc > 1.0:
            return 1.0, 0.0, True
        return acc, 0.0, False
    brk = -force * wheel_radius / brake_max
    if brk > 1.0:
        return 0.0, 1.0, True
    return 0.0, brk, False


def reference(t_cycle, v_cycle, dt: float, n_steps: int, preview: float):
    """The cycle at every step: (V_ref [m/s], a_ff [m/s^2]).

    V_ref is the cycle linearly interpolated; a_ff is the cycle's acceleration at
    ``preview`` seconds ahead, as a centred 1 s difference (a 1 Hz trace has a
    piecewise-constant slope; the centred difference smooths its corners).
    """
    t = np.arange(n_steps) * dt
    v_ref = np.interp(t, t_cycle, v_cycle)
    t_end = float(t_cycle[-1])
    hi = np.minimum(t + preview + 0.5, t_end)
    lo = np.clip(t + preview - 0.5, 0.0, t_end)
    a_ff = (np.interp(hi, t_cycle, v_cycle) - np.interp(lo, t_cycle, v_cycle)) / np.maximum(hi - lo, dt)
    return np.ascontiguousarray(v_ref), np.ascontiguousarray(a_ff)
