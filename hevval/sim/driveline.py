"""Driveline and vehicle component: the rigid-shaft dynamics of paper eqs. (14)-(27).

Torques go forward from the engine and motor through clutch, gearbox (16) and final drive
(23) to the wheels; speeds come back from the vehicle (26) and the shafts.  With the gear
engaged the gearbox torque is eliminated: with K = i_g i_0 / r and the efficiency factor E
(eta_g eta_0 driving, 1 / (eta_g eta_0) dragged)

    a = (K E T_src - F_b - F_road) / (M + K^2 E J_up),   T_gi = T_src - J_up K a,

M = m + J_w / r^2 (27).  Explicit Euler; the vehicle never rolls backwards (the step in
which it comes to rest is clipped at V = 0, where the brake gives only what stops it).
"""

from __future__ import annotations

from hevval.sim._jit import component, kernel
from hevval.sim.plant import through_efficiency


@kernel
def solve_engaged(t_src, j_up, k, eta_g, eta0, f_b, f_rl, m_eff):
    """Vehicle acceleration [m/s^2], gearbox input torque [N m] and efficiency factor E
    with the gear engaged (rigid input shaft)."""
    e = eta_g * eta0
    a = (k * e * t_src - f_b - f_rl) / (m_eff + k * k * e * j_up)
    t_gi = t_src - j_up * k * a
    if t_gi < 0.0:
        e = 1.0 / (eta_g * eta0)
        a = (k * e * t_src - f_b - f_rl) / (m_eff + k * k * e * j_up)
        t_gi = t_src - j_up * k * a
        if t_gi > 0.0:  # on the boundary: no torque through the gears, no loss
            e = 1.0
            a = (k * t_src - f_b - f_rl) / (m_eff + k * k * j_up)
            t_gi = t_src - j_up * k * a
    return a, t_gi, e


@kernel
def applied_brake_force(f_b, f_stop, stops, at_rest):
    """The force [N] the mechanical brake applies this step: the commanded ``f_b``; in the step
    where the vehicle comes to rest, only the ``f_stop`` that stops it (friction gives no more
    than it needs, never more than commanded); 0 at rest (no motion, no work).

    The energy balance books the brake's work from this force, not as what Newton's law leaves
    over, so a dynamics error opens the balance instead of reappearing as brake energy."""
    if at_rest:
        return 0.0
    if stops:
        return min(f_b, max(f_stop, 0.0))
    return f_b


@kernel
def advance_speed(v, a_v, dt):
    """(speed [m/s] after a step of ``dt`` [s] at ``a_v`` [m/s^2], the acceleration actually
    taken, whether the bus came to rest within the step): a bus at rest is not pushed
    backwards, and one that would roll back within the step stops at 0."""
    if v <= 0.0 and a_v < 0.0:
        a_v = 0.0
    v_new = v + a_v * dt
    stops = v_new < 0.0
    if stops:
        v_new = 0.0
        a_v = -v / dt
    return v_new, a_v, stops


@component
def step(engaged, locked, t_e, t_m, t_c, v, w_in, w_e, kk, i_g, eta_g, f_b, f_rl, m_eff, p):
    """One step of the shafts and the vehicle with engine torque ``t_e``, motor torque ``t_m``
    and (slipping) clutch torque ``t_c`` [N m], brake force ``f_b`` and road load ``f_rl`` [N]
    evaluated at this step's start; ``kk`` = i_g i_0 / r [1/m] (0 in neutral).  Engaged: one
    speed state (V) with the clutch locked, V and w_e (14)-(15) slipping; neutral: V, w_in and
    (clutch not locked) w_e (18)-(22).  Returns (V, w_in, w_e, dV/dt, clutch torque, gearbox
    input and output torque, wheel torque [N m], the brake force applied [N])."""
    dt = p.run.dt
    j_e, j_in, j_m = p.engine.j_e, p.driveline.j_in, p.motor.j_m
    i0, eta0, r = p.driveline.i0, p.driveline.eta0, p.body.wheel_radius
    v0 = v
    t_gi = 0.0
    t_go = 0.0
    if engaged:
        if locked:
            t_src, j_up = t_e + t_m, j_e + j_in + j_m
        else:
            t_src, j_up = t_c + t_m, j_in + j_m
        a_v, t_gi, e_fac = solve_engaged(t_src, j_up, kk, eta_g, eta0, f_b, f_rl, m_eff)
        v_new, a_v, stops = advance_speed(v, a_v, dt)
        t_gi = t_src - j_up * kk * a_v
        t_go = through_efficiency(t_gi, i_g, eta_g)
        t_w = through_efficiency(t_go, i0, eta0)
        f_b_app = applied_brake_force(f_b, t_w / r - f_rl - m_eff * a_v, stops, v0 <= 0.0 and v_new <= 0.0)
        v = v_new
        w_in = kk * v
        if locked:
            w_e = w_in
        else:
            w_e = max(w_e + dt * (t_e - t_c) / j_e, 0.0)
    else:
        a_v = (-f_b - f_rl) / m_eff
        v_new, a_v, stops = advance_speed(v, a_v, dt)
        f_b_app = applied_brake_force(f_b, -f_rl - m_eff * a_v, stops, v0 <= 0.0 and v_new <= 0.0)
        t_w = 0.0
        v = v_new
        if locked:
            w_in = w_in + dt * (t_e + t_m) / (j_e + j_in + j_m)
            w_e = w_in
            t_c = t_e - j_e * (t_e + t_m) / (j_e + j_in + j_m)
        else:
            w_in = w_in + dt * (t_c + t_m) / (j_in + j_m)
            w_e = max(w_e + dt * (t_e - t_c) / j_e, 0.0)
    if locked and engaged:
        t_c = t_e - j_e * kk * a_v
    return v, w_in, w_e, a_v, t_c, t_gi, t_go, t_w, f_b_app


@component
def gear_terms(engaged, gear, ratios, effs, p):
    """(i_g [-], eta_g [-], K = i_g i_0 / r [1/m]) of the engaged ``gear``; (0, 1, 0) in neutral
    or speed testing (no path from the gearbox to the wheels, eqs. (16), (23))."""
    if engaged:
        i_g = ratios[gear - 1]
        return i_g, effs[gear - 1], i_g * p.driveline.i0 / p.body.wheel_radius
    return 0.0, 1.0, 0.0
