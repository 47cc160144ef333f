"""Clutch component: the state machine of the paper's Fig. 4 (open, slipping, locked) with
the friction torque (12)-(15) and the lock as a plastic impact.  Capacity and actuator twins
in :mod:`hevval.sim.plant`."""

from __future__ import annotations

from hevval.sim import clutch_friction
from hevval.sim._jit import component
from hevval.sim._records import ClutchState, VehicleState
from hevval.sim.driveline import solve_engaged
from hevval.sim.plant import lag
from hevval.sim.states import LOCK, OPEN, SLIP


@component
def state_step(cl_state, engaged, t_e, t_m, cap, w_e, w_in, v, kk, eta_g, f_b, f_rl, m_eff, t_load, p):
    """The clutch state after this step's torques, and the slipping clutch's torque [N m].

    A locked clutch slips when the torque it must carry exceeds gamma T_c,max (static
    friction, (13)); it opens when the capacity is zero.  A slipping clutch transmits
    sign(slip) T_c,max (12) and locks when the slip is below the lock threshold or changes
    sign within the step and the static capacity carries the locked shafts' torque; locking is
    a plastic impact of the engine with the rest of the driveline (momentum kept).  Returns
    (state, clutch torque, w_e, w_in [rad/s], V [m/s], the kinetic energy the lock dissipated [J]).

    With the compliant driveline (:mod:`hevval.sim.shaft`) and a gear engaged, the locked system is
    the upstream body alone (engine, input shaft, motor) loaded by the gearbox input torque
    ``t_load`` [N m] the shaft put on it in the last step, and the lock is an impact with the input
    shaft and motor only (the spring transmits no impulse); the rigid path does not read ``t_load``."""
    dt = p.run.dt
    j_e, j_in, j_m = p.engine.j_e, p.driveline.j_in, p.motor.j_m
    shaft = engaged and p.driveline.drv_compliant != 0.0
    eta0, gamma = p.driveline.eta0, p.clutch.gamma
    t_c = 0.0
    e_lock = 0.0
    if cl_state == LOCK:
        if shaft:
            t_c_req = t_e - j_e * (t_e + t_m - t_load) / (j_e + j_in + j_m)
        elif engaged:
            a_v, t_gi_l, e_l = solve_engaged(t_e + t_m, j_e + j_in + j_m, kk, eta_g, eta0, f_b, f_rl, m_eff)
            t_c_req = t_e - j_e * kk * a_v
        else:
            alpha = (t_e + t_m) / (j_e + j_in + j_m)
            t_c_req = t_e - j_e * alpha
        if cap <= 0.0:
            cl_state = OPEN
        elif abs(t_c_req) > gamma * cap:
            cl_state = SLIP
    elif cap <= 0.0:
        cl_state = OPEN
    elif cl_state == OPEN:
        cl_state = SLIP
    if cl_state == SLIP:
        slip = w_e - w_in
        if shaft:
            t_c_req = t_e - j_e * (t_e + t_m - t_load) / (j_e + j_in + j_m)
        elif engaged:
            a_l, _tg, _e = solve_engaged(t_e + t_m, j_e + j_in + j_m, kk, eta_g, eta0, f_b, f_rl, m_eff)
            t_c_req = t_e - j_e * kk * a_l
        else:
            t_c_req = t_e - j_e * (t_e + t_m) / (j_e + j_in + j_m)
        s_dir = 1.0 if slip > 0 else -1.0
        if slip == 0.0:
            s_dir = 1.0 if t_c_req >= 0 else -1.0
        tc_try = s_dir * cap
        # predicted slip after this step, clutch slipping
        if shaft:
            dw_in = (tc_try + t_m - t_load) / (j_in + j_m)
        elif engaged:
            a_s, _tg, _e = solve_engaged(tc_try + t_m, j_in + j_m, kk, eta_g, eta0, f_b, f_rl, m_eff)
            dw_in = kk * a_s
        else:
            dw_in = (tc_try + t_m) / (j_in + j_m)
        slip_next = slip + dt * ((t_e - tc_try) / j_e - dw_in)
        if (abs(slip) < p.clutch.w_lock or slip * slip_next < 0.0) and abs(t_c_req) <= gamma * cap:
            j_rest = j_in + j_m + (m_eff / (kk * kk) if engaged and not shaft else 0.0)
            w_c = (j_e * w_e + j_rest * w_in) / (j_e + j_rest)
            e_lock = 0.5 * j_e * j_rest / (j_e + j_rest) * slip * slip
            w_e = w_c
            w_in = w_c
            if engaged and not shaft:
                v = w_c / kk
            cl_state = LOCK
        else:
            t_c = tc_try
    return cl_state, t_c, w_e, w_in, v, e_lock


@component
def actuate(cs, x_cmd, a_c, c_x, c_t, real, slip, p):
    """The actuator's first-order lag (13) from the state ``cs`` (:class:`~hevval.sim._records.ClutchState`)
    towards ``x_cmd`` [rad] (``a_c`` = exp(-dt / tau_c)) and the kinetic capacity there [N m]
    (:func:`hevval.sim.clutch_friction.capacity` at slip ``slip`` [rad/s] and the facings'
    temperature of the state): (state after, capacity)."""
    pos = lag(cs.pos, x_cmd, a_c)
    return ClutchState(cs.state, pos, cs.temp, cs.heat), clutch_friction.capacity(pos, c_x, c_t, real, slip, cs.temp, p)


@component
def advance(cs, engaged, t_e, t_m, cap, veh, kk, eta_g, f_b, f_rl, m_eff, t_load, p):
    """:func:`state_step` over the records: (clutch state after, clutch torque [N m], the vehicle
    state ``veh`` (:class:`~hevval.sim._records.VehicleState`) after a lock's impact, the kinetic
    energy the lock dissipated [J])."""
    state, t_c, w_e, w_in, v, e_lock = state_step(cs.state, engaged, t_e, t_m, cap, veh.w_e, veh.w_in, veh.v, kk,
                                                  eta_g, f_b, f_rl, m_eff, t_load, p)
    return ClutchState(state, cs.pos, cs.temp, cs.heat), t_c, VehicleState(v, veh.x, w_in, w_e, veh.twist, veh.rel), e_lock
