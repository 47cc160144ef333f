"""The compiled step loop: driver -> HCU -> plant, fixed step, rigid shafts (or, with
``[driveline] model = "compliant"``, the shaft of :mod:`hevval.sim.shaft`).

The loop sequences the components (driver.py, hcu/, engine.py, amt.py, clutch.py,
driveline.py, battery.py / battery_rc.py, energy.py; the true-plant variants shaft.py, engine_delay.py
and clutch_friction.py) and records the channels.

Forward-facing (paper Fig. 3): torques go forward from the engine and motor
through clutch, gearbox and final drive to the wheels; speeds come back from
the integrated vehicle and shaft dynamics.  The shafts are rigid, so the
number of speed states depends on the clutch and AMT states:

* gear engaged, clutch locked:  one state V; w_e = w_in = i_g i_0 V / r;
* gear engaged, clutch slip/open: V and w_e (14)-(15);
* neutral or speed testing:  V, w_in and (clutch not locked) w_e (18)-(22),
  the input-shaft inertia including the engine only when the clutch is locked.

The engaged solve eliminates the gearbox torque: with K = i_g i_0 / r and the
efficiency factor E (eta_g eta_0 driving, 1/(eta_g eta_0) dragged, eqs. (16), (23))

    a = (K E T_src - F_b - F_road) / (M + K^2 E J_up),   T_gi = T_src - J_up K a,

M = m + J_w / r^2 (27).  Explicit Euler on the speeds; every energy flow is
accumulated with mid-step speeds (x_k + x_k+1) / 2, which makes the discrete
kinetic-energy change equal the work of the step exactly, so the energy
balance closes up to the book-kept discrete events (clutch lock and gear
engagement snaps, counted as clutch / synchroniser losses).  Each flow is booked
from the component that makes it (the brake's applied force, the road load, the
engine's torque and speed), never as Newton's remainder, so a dynamics error
shows in the balance.
"""

from __future__ import annotations

import math

from numba import njit

from hevval.sim import (amt, battery_rc, clutch, clutch_friction, driveline, driver, energy, engine, engine_delay,
                        motor, record, shaft)
from hevval.sim._jit import OPTIONS
from hevval.sim._records import params
from hevval.sim.hcu import antijerk, braking, engagement, gearshift, strategy
from hevval.sim.hcu.gearshift import ShiftState
from hevval.sim.hcu.coordination import motor_limits_within_battery
from hevval.sim.hcu.interface import EmsInput, EmsState, StrategyMaps
from hevval.sim.hcu.modes import ENGINE_ONLY, EV, HEV, REGEN
from hevval.sim.hcu.strategy import ems_step
from hevval.sim.layout import *  # noqa: F403  (index constants)
from hevval.sim.engine import ENG_THROTTLE
from hevval.sim.plant import interp1, lag, motor_limits, motor_power, road_load
from hevval.sim.states import ENGAGED, LOCK, OPEN


@njit(nogil=True, **OPTIONS)
def run_loop(P, fl_x, fl_max, fl_mot, fm_x, fm_y, fm_z, ml_x, ml_max, ml_min, mp_x, mp_y, mp_z,
             b_soc, b_ocv, b_rd, b_rc, c_x, c_t, ratios, effs, e_mu, e_w, e_tdem, e_tmh,
             sh_p, sh_up, sh_dn, rc_soc, rc_r1c, rc_r1d, rc_r2c, rc_r2d, cyc_v, ref_v, ref_a, n_steps, decim, rec, S):
    """Simulate ``n_steps`` steps of the cycle ``cyc_v`` [m/s] (tracking is judged against it) with
    the driver's reference ``ref_v`` [m/s] and feed-forward ``ref_a`` [m/s^2]
    (:func:`hevval.sim.reference.reference`); every ``decim``-th step into ``rec`` (:data:`RECORD`),
    the accumulators into ``S`` (:data:`STATS`; ``S[S_STATUS]`` 1 when the cycle could not be
    followed).  ``P`` is the flat parameter vector (:data:`PARAMS`); the components inlined here
    read it as the named record ``p`` (:mod:`hevval.sim.spec`), the ones compiled as calls open
    the record themselves (a record of 90 floats passed by value cost 20 % of a step)."""
    p = params(P)
    dt, r, i0, eta0 = p.run.dt, p.body.wheel_radius, p.driveline.i0, p.driveline.eta0
    m_eff = p.body.mass + p.body.wheel_inertia / (r * r)
    j_e, j_m, j_in = p.engine.j_e, p.motor.j_m, p.driveline.j_in
    w_idle = p.engine.w_idle
    a_thr, a_m, a_c = math.exp(-dt / p.engine.thr_tau), math.exp(-dt / p.motor.tau_m), math.exp(-dt / p.clutch.tau_c)

    # -- state ----------------------------------------------------------------------
    # plant: vehicle speed [m/s] and distance [m], AMT, shaft speeds [rad/s], clutch, lags, SOC
    v, x = ref_v[0], 0.0
    gear = gear_cmd = 1
    amt_state, speedtest_t = ENGAGED, 0.0
    w_in = ratios[0] * i0 * v / r
    w_e = max(w_idle, w_in)
    cl_state, cl_pos, thr, t_m, soc = OPEN, 0.0, 0.0, 0.0, p.run.soc0
    eng_buf = engine_delay.stack_buffer()  # the transport delay's ring buffer, on this function's stack
    eng_ring, eng_i = engine_delay.start(eng_buf, p.engine.eng_delay, dt)
    comp, th, rel = p.driveline.drv_compliant != 0.0, 0.0, 0.0  # compliant driveline: twist [rad], rel. speed (shaft.py)
    v1 = v2 = h = 0.0  # battery RC-branch voltages and hysteresis [V] (battery_rc.py)
    rc_k = battery_rc.coefficients(p)
    # integrators of the idle and speed PIs (1), the driver and the mu adaptation (31)
    i_idle = i_spd = i_drv = i_mu = 0.0
    # HCU: energy-management mode, gearshift phases (3.2), clutch engagement phases (3.3)
    mode, ems_st, sid = EV, EmsState(EV, 0.0, 0.0, 0.0), int(p.hcu.ems_strategy)
    maps = StrategyMaps(fl_x=fl_x, fl_max=fl_max, fl_mot=fl_mot, fm_x=fm_x, fm_y=fm_y, fm_z=fm_z, ml_x=ml_x,
                        ml_max=ml_max, ml_min=ml_min, mp_x=mp_x, mp_y=mp_y, mp_z=mp_z, ratios=ratios, effs=effs,
                        e_mu=e_mu, e_w=e_w, e_tdem=e_tdem, e_tmh=e_tmh, sh_p=sh_p, sh_up=sh_up, sh_dn=sh_dn)
    sh = ShiftState(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.0, False, -1e9, 1)  # no shift, first gear commanded
    shift_phase, shift_open, eng_st, cl_phase = 0, False, engagement.IDLE, 0
    # values of the previous step the controllers and state machines look at
    a_in_prev = t_gi_prev = t_e_prev = tm_tgt_prev = te_tgt_prev = t_sum_prev = brake_prev = 0.0
    follow_t = after_shift = 0.0
    S[S_KE0] = 0.5 * m_eff * v * v + 0.5 * (j_in + j_m) * w_in * w_in + 0.5 * j_e * w_e * w_e
    cl_temp, cl_heat, th_b, th_gdt, cl_fric = clutch_friction.start(S, p)  # facing temperature [degC]
    row = 0
    for k in range(n_steps):
        t = k * dt
        # ---------------- cycle and driver ----------------------------------------
        v_ref = ref_v[k]
        g_drv = gear if amt_state == ENGAGED else gear_cmd
        t_m_lo, t_m_hi = motor_limits(w_in, ml_x, ml_max, ml_min)
        t_e_max = interp1(fl_x, fl_max, min(max(w_in, w_idle), p.engine.w_emax))
        t_max_in = t_e_max + t_m_hi
        accel, brake, i_drv = driver.step(v_ref, ref_a[k], v, i_drv, m_eff, ratios[g_drv - 1] * i0,
                                          effs[g_drv - 1] * eta0, t_max_in, p)

        # ---------------- HCU: demand, mu (31), battery limits ------------------------
        t_dem = accel * t_max_in
        mu, i_mu = strategy.equivalence_factor(soc, i_mu, p)
        voc, r_d, r_c, p_dis, p_chg = battery_rc.power_limits(soc, h + v1 + v2, p, b_soc, b_ocv, b_rd, b_rc)
        t_m_lo_b, t_m_hi_b = motor_limits_within_battery(t_m_lo, t_m_hi, w_in, p_dis, p_chg, mp_x, mp_y, mp_z, p)

        # ---------------- HCU: energy management (pluggable, hcu/strategy.py) ---------------
        ems_in = EmsInput(t_dem, accel, v, w_in, gear if amt_state == ENGAGED else 0, soc, mu, t_e_max,
                          t_m_lo_b, t_m_hi_b, p_dis, p_chg, voc, r_d, r_c, dt)
        ems_out, ems_st = ems_step(sid, ems_in, ems_st, P, maps)
        mode, t_e_tgt, t_m_tgt = ems_out.mode, ems_out.t_e, ems_out.t_m
        t_m_tgt, brake_wheel = braking.blend(mode, accel, brake, v, t_m_tgt, t_m_lo_b, amt_state, shift_phase,
                                             ratios[g_drv - 1], effs[g_drv - 1], p)

        # ---------------- HCU: shift map and gearshift phases (3.2), hcu/gearshift.py ----------
        w_out = v * i0 / r
        sh, t_e_tgt, t_m_tgt, brake_wheel, eng_speed_mode, w_e_ref, spd_ff, shift_done = gearshift.step(
            sh, t, v, v_ref, gear, amt_state, cl_state, cl_phase, mode, ems_out.gear, w_in, w_idle, t_e_prev, t_m,
            brake, t_dem, t_e_tgt, t_m_tgt, brake_wheel, t_m_lo, t_m_hi, t_m_lo_b, t_m_hi_b, t_e_max, g_drv,
            te_tgt_prev, tm_tgt_prev, ratios, effs, S, P)
        shift_phase, shift_open, gear_cmd = sh.phase, sh.clutch_open, sh.gear_cmd
        after_shift = 5.0 if shift_done else after_shift  # catch-up: not judged until the error is < 1 km/h

        # ---------------- HCU: clutch intention (28) and engagement phases (3.3), hcu/engagement.py ----
        eng_st, cl_pos_cmd, t_e_tgt, t_m_tgt, eng_speed_mode, w_e_ref, spd_ff, t_sum_prev = engagement.step(
            eng_st, sh, t, mode, cl_state, gear, w_in, w_e, w_out, te_tgt_prev, t_e_prev, t_dem, t_e_tgt, t_m_tgt,
            t_m_lo_b, t_m_hi_b, eng_speed_mode, w_e_ref, spd_ff, a_in_prev, t_sum_prev, maps, c_x, c_t, S, p)
        cl_phase = eng_st.phase

        # ---------------- HCU: anti-jerk and acceleration limits (hcu/antijerk.py) -----------
        t_e_tgt, t_m_tgt, t_sum_prev, brake_wheel = antijerk.limit(
            t_e_tgt, t_m_tgt, t_sum_prev, te_tgt_prev, tm_tgt_prev, brake_wheel, brake_prev,
            gear if amt_state == ENGAGED else 0, shift_phase == 2, cl_state == LOCK, cl_phase == 2, v, t_e_max,
            t_m_lo_b, t_m_hi_b, m_eff, ratios, effs, p)
        brake_prev = brake_wheel

        # ---------------- plant: engine ECU (1), engine (2)-(3) ------------------------------
        thr_cmd, eng_mode, i_idle, i_spd, w_e_ref = engine.ecu(eng_speed_mode, cl_state == LOCK, w_e, w_e_ref, spd_ff,
                                                               t_e_tgt, t_e_max, w_idle, i_idle, i_spd, p,
                                                               fl_x, fl_max, fl_mot)
        thr_cmd_d, eng_i = engine_delay.step(eng_buf, eng_ring, eng_i, thr_cmd)
        thr, t_e, mf = engine.step(thr, thr_cmd_d, a_thr, w_e, fl_x, fl_max, fl_mot, fm_x, fm_y, fm_z)
        t_e_prev, tm_tgt_prev, te_tgt_prev = t_e, t_m_tgt, t_e_tgt

        # ---------------- plant: motor (4)-(5), clutch actuator (12)-(13), brake ----------
        t_m_cmd, t_m = motor.step(t_m, t_m_tgt, t_m_lo_b, t_m_hi_b, t_m_lo, t_m_hi, a_m)
        cl_pos = lag(cl_pos, cl_pos_cmd, a_c)
        cap = clutch_friction.capacity(cl_pos, c_x, c_t, cl_fric, w_e - w_in, cl_temp, p)
        f_b = brake_wheel / r

        # ---------------- plant: AMT state machine (Fig. 5) ---------------------------------
        amt_state, gear, speedtest_t, w_in, v, w_out, w_e, e_sync = amt.step(
            amt_state, gear, gear_cmd, t_gi_prev, w_in, w_out, v, w_e, speedtest_t, cl_state == LOCK, m_eff, ratios, p)
        S[S_E_SYNC_LOSS] += e_sync  # the synchroniser's and the clutch's impacts (below) as losses

        # ---------------- plant: dynamics (14)-(27) -----------------------------------------
        f_rl = road_load(v, p.body.rl_a, p.body.rl_b, p.body.rl_c)
        engaged = amt_state == ENGAGED
        i_g, eta_g, kk = driveline.gear_terms(engaged, gear, ratios, effs, p)
        cl_state, t_c, w_e, w_in, v, e_lock = clutch.state_step(cl_state, engaged, t_e, t_m, cap, w_e, w_in, v, kk,
                                                                eta_g, f_b, f_rl, m_eff, t_gi_prev, p)
        S[S_E_CLUTCH_LOSS] += e_lock
        v0, w_in0, w_e0 = v, w_in, w_e
        v, w_in, w_e, a_v, t_c, t_gi, t_go, t_w, f_b_app, th, rel = shaft.advance(
            comp, engaged, cl_state == LOCK, t_e, t_m, t_c, v, w_in, w_e, th, kk, i_g, eta_g, f_b, f_rl, m_eff, S, P)
        t_gi_prev = t_gi
        a_in_prev = (w_in - w_in0) / dt
        x += 0.5 * (v0 + v) * dt

        # ---------------- plant: battery (8)-(11), RC branches and hysteresis (battery_rc.py) --
        p_el = motor_power(t_m, w_in0, mp_x, mp_y, mp_z)
        p_term = -(p_el + p.battery.p_aux)
        # (10) with the V_oc (source voltage) and R of this step's SOC, already looked up for the HCU
        i_b, u_b, u_r, i_eff, soc, ocv, v1, v2, h = battery_rc.step(p_term, voc, r_d, r_c, soc, v1, v2, h, rc_k, S, p,
                                                                    b_soc, b_ocv, rc_soc, rc_r1c, rc_r1d, rc_r2c, rc_r2d)

        # ---------------- energy book-keeping (mid-step speeds) ---------------------------
        energy.book(S, p, mf, t_e, t_c, cl_state != LOCK, t_m, p_el, u_b, i_b, u_r, i_eff, ocv, engaged, i_g, t_gi,
                    t_go, t_w, f_b_app, f_rl, v0, v, w_e0, w_e, w_in0, w_in, r, rel)
        cl_temp, cl_heat = clutch_friction.heat(cl_temp, cl_heat, th_b, th_gdt, S, p)

        # ---------------- tracking statistics and the can-not-follow check (record.py) -------
        after_shift, follow_t = record.follow(S, cyc_v[k], v, shift_phase == 0 and accel < 0.999, after_shift,
                                              follow_t, p)
        if follow_t > p.run.follow_time:
            record.failed(S, k, t, v, cyc_v[k])
            return row

        # ---------------- record (record.write_row: the RECORD channels in their order) -------
        if k % decim == 0 and row < rec.shape[0]:
            record.write_row(
                rec[row], (thr_cmd, thr, w_e, t_e, mf, eng_mode, w_e_ref if eng_mode != ENG_THROTTLE else w_e),
                (t_m_cmd, t_m, w_in, p_el), (i_b, u_b, soc, u_b * i_b), (cl_pos_cmd, cl_pos, w_in, cl_state, t_c),
                (gear_cmd, gear, amt_state, w_in, w_in / i_g if comp and engaged else v * i0 / r, t_go),
                (v, f_b_app * r, x, a_v), (accel, brake, cyc_v[k]),
                (t_dem, t_e_tgt, t_m_tgt, ENGINE_ONLY if (mode == HEV and abs(t_m_tgt) < 1.0) else mode, mu,
                 shift_phase, cl_phase))
            row += 1

    record.finish(S, 0.5 * m_eff * v * v + 0.5 * (j_in + j_m) * w_in * w_in + 0.5 * j_e * w_e * w_e, x, soc,
                  n_steps)
    return row
