"""The HCU's anti-jerk and acceleration limits on the torque set points and the brake.

With a gear engaged the set points' sum moves no faster than the rate that gives the
comfort jerk at the wheels, from the engaged solve da/dT = K E / (M + K^2 E J_up)
(paper eqs. (23)-(27), K = i_g i_0 / r), and (optionally) stays below what gives the
largest acceleration a passenger-carrying bus should make.  The engine's share is the
clutch torque while it slips (clutch phase B), so there the motor takes all of the
correction.  Off in shift phase B (the synchronisation owns the torque).  The mechanical
brake is applied no faster than the same jerk less what the powertrain's own fall used
this step (released freely; at standstill unlimited).
"""

from __future__ import annotations

from hevval.sim._jit import component
from hevval.sim.plant import road_load

@component
def limit(t_e_tgt, t_m_tgt, t_sum_prev, te_tgt_prev, tm_tgt_prev, brake_wheel, brake_prev, engaged_gear,
          sync_phase, cl_locked, cl_slip_phase, v, t_e_max, t_m_lo, t_m_hi, m_eff, ratios, effs, p):
    """(engine target, motor target [N m], their sum for the next step, brake torque at the
    wheels [N m]) after the limits.  ``engaged_gear``: the gear, or 0 when the AMT is not
    engaged; ``sync_phase``: shift phase B is running; ``cl_slip_phase``: clutch phase B
    (the engine's torque is the clutch's); ``t_m_lo``/``t_m_hi``: the battery-limited motor range."""
    dt = p.run.dt
    r = p.body.wheel_radius
    t_sum = t_e_tgt + t_m_tgt
    f_pt_drop = 0.0  # fall of the powertrain's force at the wheels this step [N]
    m_tot = m_eff
    if engaged_gear > 0 and not sync_phase:
        kk_j = ratios[engaged_gear - 1] * p.driveline.i0 / r
        e_j = effs[engaged_gear - 1] * p.driveline.eta0
        j_up_j = p.driveline.j_in + p.motor.j_m + (p.engine.j_e if cl_locked else 0.0)
        m_tot = m_eff + kk_j * kk_j * e_j * j_up_j
        t_hi = 1e12
        if p.hcu.accel_max > 0.0:
            f_rl_now = road_load(v, p.body.rl_a, p.body.rl_b, p.body.rl_c)
            t_hi = (p.hcu.accel_max * m_tot + f_rl_now) / (kk_j * e_j)
        rate = p.hcu.jerk_max * m_tot / (kk_j * e_j) * dt if p.hcu.jerk_max > 0.0 else 1e12
        t_lim = min(max(t_sum, t_sum_prev - rate), t_sum_prev + rate, max(t_hi, t_sum_prev - rate))
        if t_lim != t_sum:
            # the correction is shared by how far each source's set point moved this step,
            # so a tip-out ramps the engine down instead of the battery standing in for it
            d = t_lim - t_sum
            engine_free = cl_locked and not cl_slip_phase
            w_e_j = abs(t_e_tgt - te_tgt_prev) if engine_free else 0.0
            w_m_j = abs(t_m_tgt - tm_tgt_prev)
            share_e = w_e_j / (w_e_j + w_m_j) if w_e_j + w_m_j > 0.0 else 0.0
            if engine_free:
                t_e_new = min(max(t_e_tgt + share_e * d, 0.0), t_e_max)
                d -= t_e_new - t_e_tgt
                t_e_tgt = t_e_new
            t_m_new = min(max(t_m_tgt + d, t_m_lo), t_m_hi)
            d -= t_m_new - t_m_tgt
            t_m_tgt = t_m_new
            if engine_free:  # what the motor could not take
                t_e_tgt = min(max(t_e_tgt + d, 0.0), t_e_max)
            t_sum = t_e_tgt + t_m_tgt
        f_pt_drop = max(t_sum_prev - t_sum, 0.0) * kk_j * e_j
    if p.hcu.jerk_max > 0.0 and v > 0.05:
        room = max(p.hcu.jerk_max * m_tot * dt - f_pt_drop, 0.0) * r
        brake_wheel = min(brake_wheel, brake_prev + room)
    return t_e_tgt, t_m_tgt, t_sum, brake_wheel
