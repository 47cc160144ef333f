"""Coordinated control of the HCU: the gearshift phases (paper 3.2) and the
clutch engagement phases (paper 3.3), as small compiled helpers the loop
calls; the phase logic itself is in :func:`hevval.sim.loop.run_loop`.

Gearshift:  A  torque ramp-down to the disengagement threshold, gear to neutral;
            B  motor speed synchronisation of the input shaft to w_t,o i_g(G_cmd);
            C  torque ramp-up to the energy-management set points.
Clutch:     A  engine speed control to max(w_idle, w_c);
            B  slip: engine in speed mode, clutch torque ramp (36)-(37),
               motor compensation T_m = T_dem - T_c (38);
            C  ramp to the energy-management set points.
"""

from __future__ import annotations

from numba import njit

from hevval.sim.plant import motor_power

NONE, PHASE_A, PHASE_B, PHASE_C = 0, 1, 2, 3


@njit(cache=True, error_model="numpy", fastmath=True)
def ramp_down(tau, duration):
    """Factor 1 -> 0 over ``duration`` [s] (linear), phase A of a shift."""
    return max(1.0 - tau / duration, 0.0)


@njit(cache=True, error_model="numpy", fastmath=True)
def ramp_up(tau, duration):
    """Factor 0 -> 1 over ``duration`` [s] (linear), phase C of a shift or an engagement."""
    return min(tau / duration, 1.0)


@njit(cache=True, error_model="numpy", fastmath=True)
def sync_reference(w0, w_target, tau, duration):
    """Speed reference [rad/s] and its derivative [rad/s^2] for phase B: a smooth step
    (3 s^2 - 2 s^3) from ``w0`` to ``w_target`` over ``duration``; the target moves with
    the output shaft, so the end value is tracked afterwards."""
    if tau >= duration:
        return w_target, 0.0
    s = tau / duration
    return w0 + (w_target - w0) * (3.0 * s * s - 2.0 * s * s * s), (w_target - w0) * 6.0 * s * (1.0 - s) / duration


@njit(cache=True, error_model="numpy", fastmath=True)
def motor_torque_within_power(t_lim, w, p_el_limit, mp_x, mp_y, mp_z):
    """The motor torque nearest ``t_lim`` (same sign) whose electric power respects the battery's
    power limit: P_el(T) <= p_el_limit for T > 0, P_el(T) >= p_el_limit for T < 0 (bisection;
    P_el is monotonic in T at fixed speed)."""
    p = motor_power(t_lim, w, mp_x, mp_y, mp_z)
    if t_lim >= 0.0:
        if p <= p_el_limit:
            return t_lim
        lo, hi = 0.0, t_lim
        if motor_power(0.0, w, mp_x, mp_y, mp_z) > p_el_limit:
            return 0.0
        for _ in range(14):
            mid = 0.5 * (lo + hi)
            if motor_power(mid, w, mp_x, mp_y, mp_z) <= p_el_limit:
                lo = mid
            else:
                hi = mid
        return lo
    if p >= p_el_limit:
        return t_lim
    lo, hi = t_lim, 0.0
    if motor_power(0.0, w, mp_x, mp_y, mp_z) < p_el_limit:
        return 0.0
    for _ in range(14):
        mid = 0.5 * (lo + hi)
        if motor_power(mid, w, mp_x, mp_y, mp_z) >= p_el_limit:
            hi = mid
        else:
            lo = mid
    return hi
