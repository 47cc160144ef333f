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

from hevval.sim._jit import component, kernel
from hevval.sim.plant import _bilinear, _cell

NONE, PHASE_A, PHASE_B, PHASE_C = 0, 1, 2, 3


@kernel
def ramp_down(tau, duration):
    """Factor 1 -> 0 over ``duration`` [s] (linear), phase A of a shift."""
    return max(1.0 - tau / duration, 0.0)


@kernel
def ramp_up(tau, duration):
    """Factor 0 -> 1 over ``duration`` [s] (linear), phase C of a shift or an engagement."""
    return min(tau / duration, 1.0)


@kernel
def sync_reference(w0, w_target, tau, duration):
    """Speed reference [rad/s] and its derivative [rad/s^2] for phase B: a smooth step
    (3 s^2 - 2 s^3) from ``w0`` to ``w_target`` over ``duration``; the target moves with
    the output shaft, so the end value is tracked afterwards."""
    if tau >= duration:
        return w_target, 0.0
    s = tau / duration
    return w0 + (w_target - w0) * (3.0 * s * s - 2.0 * s * s * s), (w_target - w0) * 6.0 * s * (1.0 - s) / duration


@kernel
def _row_power(mp_y, mp_z, i, fx, t):
    """P_el [W] of the power map at torque ``t`` on the speed row (cell ``i``, fraction ``fx``)."""
    ny = mp_y.shape[0]
    t = min(max(t, mp_y[0]), mp_y[ny - 1])
    j = _cell(mp_y, t)
    return _bilinear(mp_z, i, j, fx, (t - mp_y[j]) / (mp_y[j + 1] - mp_y[j]))


@kernel
def motor_torque_within_power(t_lim, w, p_el_limit, mp_x, mp_y, mp_z):
    """The motor torque [N m] nearest ``t_lim``, between 0 and ``t_lim``, whose electric
    power respects the battery's limit ``p_el_limit`` [W]: P_el(T) <= limit for T >= 0
    (power drawn), P_el(T) >= limit for T < 0 (charging); 0 when not even zero torque does.

    At fixed speed ``w`` [rad/s] the bilinear power map (6)-(7) is piecewise linear in T,
    so the answer is exact: walk from ``t_lim`` towards zero over the map's torque nodes
    and solve the first segment that reaches the limit.  No monotonicity is assumed (the
    map's standstill row, all losses, is not)."""
    sgn = 1.0 if t_lim >= 0.0 else -1.0
    nx, ny = mp_x.shape[0], mp_y.shape[0]
    x = min(max(abs(w), mp_x[0]), mp_x[nx - 1])
    i = _cell(mp_x, x)
    fx = (x - mp_x[i]) / (mp_x[i + 1] - mp_x[i])
    prev_g = sgn * (_row_power(mp_y, mp_z, i, fx, t_lim) - p_el_limit)  # > 0: beyond the limit
    if prev_g <= 0.0:
        return t_lim
    # beyond the map's torque axis the power is held, so the search starts at its end;
    # then the nodes strictly between there and 0, nearest t_lim first, then 0 itself
    t_c = min(max(t_lim, mp_y[0]), mp_y[ny - 1])
    prev_t = t_c
    k = _cell(mp_y, t_c)
    if sgn > 0.0:
        while k >= 0 and mp_y[k] >= t_c:
            k -= 1
    else:
        k += 1
        while k < ny and mp_y[k] <= t_c:
            k += 1
    while True:
        if sgn > 0.0:
            t_k = mp_y[k] if (k >= 0 and mp_y[k] > 0.0) else 0.0
        else:
            t_k = mp_y[k] if (k < ny and mp_y[k] < 0.0) else 0.0
        g_k = sgn * (_row_power(mp_y, mp_z, i, fx, t_k) - p_el_limit)
        if g_k <= 0.0:
            return t_k + g_k * (prev_t - t_k) / (g_k - prev_g)
        if t_k == 0.0:
            return 0.0
        prev_t, prev_g = t_k, g_k
        k = k - 1 if sgn > 0.0 else k + 1


@component
def motor_limits_within_battery(t_lo, t_hi, w, p_dis, p_chg, mp_x, mp_y, mp_z, p):
    """(lowest, highest) motor torque [N m] within the envelope (``t_lo``, ``t_hi``, eq. (4)) whose
    electric power (6) keeps the pack within its charge ``p_chg`` and discharge ``p_dis`` limits
    [W, both >= 0 when available] after the auxiliaries' draw."""
    hi = motor_torque_within_power(t_hi, w, max(p_dis, 0.0) - p.battery.p_aux, mp_x, mp_y, mp_z)
    lo = motor_torque_within_power(t_lo, w, -max(p_chg, 0.0) - p.battery.p_aux, mp_x, mp_y, mp_z)
    return lo, hi
