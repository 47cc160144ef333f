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
from hevval.sim._jit import OPTIONS, component
from hevval.sim._records import (AmtState, BatteryState, ClutchState, DriverState, EmsState, EngineState, MotorState,
                                 MuState, ShiftState, SignalsState, VehicleState, WatchState, params)
from hevval.sim.hcu import antijerk, braking, engagement, gearshift, strategy
from hevval.sim.hcu.coordination import motor_limits_within_battery
from hevval.sim.hcu.interface import EmsInput, StrategyMaps
from hevval.sim.hcu.modes import ENGINE_ONLY, EV, HEV, REGEN
from hevval.sim.hcu.strategy import ems_step
from hevval.sim.layout import *  # noqa: F403  (index constants)
from hevval.sim.engine import ENG_THROTTLE
from hevval.sim.plant import interp1, motor_limits, motor_power, road_load
from hevval.sim.spec import loop_signature
from hevval.sim.states import ENGAGED, LOCK, OPEN


@component
def kinetic_energy(veh, m_eff, j_up, j_e):
    """Kinetic energy [J] of the vehicle state ``veh``: the vehicle with its wheels (``m_eff``
    [kg]), the input shaft with the motor (``j_up``) and the engine (``j_e``) [kg m^2]."""
    return 0.5 * m_eff * veh.v * veh.v + 0.5 * j_up * veh.w_in * veh.w_in + 0.5 * j_e * veh.w_e * veh.w_e


@njit(loop_signature(), nogil=True, **OPTIONS)  # the one signature, from the spec (AOT too)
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
    comp = p.driveline.drv_compliant != 0.0  # the compliant driveline with backlash (shaft.py)
    rc_k = battery_rc.coefficients(p)  # the RC branches' step coefficients
    eng_buf = engine_delay.stack_buffer()  # the transport delay's ring buffer, on this function's stack
    eng_ring, ring_i = engine_delay.start(eng_buf, p.engine.eng_delay, dt)
    sid = int(p.hcu.ems_strategy)
    maps = StrategyMaps(fl_x=fl_x, fl_max=fl_max, fl_mot=fl_mot, fm_x=fm_x, fm_y=fm_y, fm_z=fm_z, ml_x=ml_x,
                        ml_max=ml_max, ml_min=ml_min, mp_x=mp_x, mp_y=mp_y, mp_z=mp_z, ratios=ratios, effs=effs,
                        e_mu=e_mu, e_w=e_w, e_tdem=e_tdem, e_tmh=e_tmh, sh_p=sh_p, sh_up=sh_up, sh_dn=sh_dn)

    # -- state: one record per component (hevval/sim/spec.py STATES), nothing else crosses a step --
    v0 = ref_v[0]
    w_in0 = ratios[0] * i0 * v0 / r
    veh = VehicleState(v0, 0.0, w_in0, max(w_idle, w_in0), 0.0, 0.0)
    eng = EngineState(0.0, 0.0, 0.0, ring_i)
    mot = MotorState(0.0)
    bat = BatteryState(p.run.soc0, 0.0, 0.0, 0.0)
    cl_temp, cl_booked, th_b, th_gdt, cl_fric = clutch_friction.start(S, p)  # facings' thermal node
    cl = ClutchState(OPEN, 0.0, cl_temp, cl_booked)
    ams = AmtState(ENGAGED, 1, 0.0)
    drv, mus = DriverState(0.0), MuState(0.0)
    ems_st = EmsState(EV, 0.0, 0.0, 0.0)
    sh = ShiftState(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.0, False, -1e9, 1)  # no shift, first gear commanded
    eng_st = engagement.IDLE
    sig = SignalsState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    watch = WatchState(0.0, 0.0)
    S[S_KE0] = kinetic_energy(veh, m_eff, j_in + j_m, j_e)
    row = 0
    for k in range(n_steps):
        t = k * dt
        v, w_in, w_e = veh.v, veh.w_in, veh.w_e
        gear, engaged = ams.gear, ams.state == ENGAGED
        locked = cl.state == LOCK
        # ---------------- cycle and driver ----------------------------------------
        g_drv = gear if engaged else sh.gear_cmd
        t_m_lo, t_m_hi = motor_limits(w_in, ml_x, ml_max, ml_min)
        t_e_max = interp1(fl_x, fl_max, min(max(w_in, w_idle), p.engine.w_emax))
        t_max_in = t_e_max + t_m_hi
        accel, brake, drv = driver.step(drv, ref_v[k], ref_a[k], v, m_eff, ratios[g_drv - 1] * i0,
                                        effs[g_drv - 1] * eta0, t_max_in, p)

        # ---------------- HCU: demand, mu (31), battery limits ------------------------
        t_dem = accel * t_max_in
        mu, mus = strategy.equivalence_factor(mus, bat.soc, p)
        voc, r_d, r_c, p_dis, p_chg = battery_rc.limits(bat, p, b_soc, b_ocv, b_rd, b_rc)
        t_m_lo_b, t_m_hi_b = motor_limits_within_battery(t_m_lo, t_m_hi, w_in, p_dis, p_chg, mp_x, mp_y, mp_z, p)

        # ---------------- HCU: energy management (pluggable, hcu/strategy.py) ---------------
        ems_in = EmsInput(t_dem, accel, v, w_in, gear if engaged else 0, bat.soc, mu, t_e_max,
                          t_m_lo_b, t_m_hi_b, p_dis, p_chg, voc, r_d, r_c, dt)
        ems_out, ems_st = ems_step(sid, ems_in, ems_st, P, maps)
        mode, t_e_tgt, t_m_tgt = ems_out.mode, ems_out.t_e, ems_out.t_m
        t_m_tgt, brake_wheel = braking.blend(mode, accel, brake, v, t_m_tgt, t_m_lo_b, ams.state, sh.phase,
                                             ratios[g_drv - 1], effs[g_drv - 1], p)

        # ---------------- HCU: shift map and gearshift phases (3.2), hcu/gearshift.py ----------
        w_out = v * i0 / r
        sh, t_e_tgt, t_m_tgt, brake_wheel, eng_speed_mode, w_e_ref, spd_ff, shift_done = gearshift.step(
            sh, t, v, ref_v[k], gear, ams.state, cl.state, eng_st.phase, mode, ems_out.gear, w_in, w_idle, sig.t_e,
            mot.t_m, brake, t_dem, t_e_tgt, t_m_tgt, brake_wheel, t_m_lo, t_m_hi, t_m_lo_b, t_m_hi_b, t_e_max, g_drv,
            sig.te_tgt, sig.tm_tgt, ratios, effs, S, P)

        # ---------------- HCU: clutch intention (28) and engagement phases (3.3), hcu/engagement.py ----
        eng_st, cl_pos_cmd, t_e_tgt, t_m_tgt, eng_speed_mode, w_e_ref, spd_ff, t_sum = engagement.step(
            eng_st, sh, t, mode, cl.state, gear, w_in, w_e, w_out, sig.te_tgt, sig.t_e, t_dem, t_e_tgt, t_m_tgt,
            t_m_lo_b, t_m_hi_b, eng_speed_mode, w_e_ref, spd_ff, sig.a_in, sig.t_sum, maps, c_x, c_t, S, p)

        # ---------------- HCU: anti-jerk and acceleration limits (hcu/antijerk.py) -----------
        t_e_tgt, t_m_tgt, t_sum, brake_wheel = antijerk.limit(
            t_e_tgt, t_m_tgt, t_sum, sig.te_tgt, sig.tm_tgt, brake_wheel, sig.brake,
            gear if engaged else 0, sh.phase == 2, locked, eng_st.phase == 2, v, t_e_max,
            t_m_lo_b, t_m_hi_b, m_eff, ratios, effs, p)

        # ---------------- plant: engine ECU (1), transport delay, engine (2)-(3) ----------------
        eng, thr_cmd, eng_mode, w_e_ref, t_e, mf = engine.advance(
            eng, eng_speed_mode, locked, w_e, w_e_ref, spd_ff, t_e_tgt, t_e_max, eng_buf, eng_ring, a_thr, p,
            fl_x, fl_max, fl_mot, fm_x, fm_y, fm_z)

        # ---------------- plant: motor (4)-(5), clutch actuator (12)-(13), brake ----------
        t_m_cmd, mot = motor.step(mot, t_m_tgt, t_m_lo_b, t_m_hi_b, t_m_lo, t_m_hi, a_m)
        t_m = mot.t_m
        cl, cap = clutch.actuate(cl, cl_pos_cmd, a_c, c_x, c_t, cl_fric, w_e - w_in, p)
        f_b = brake_wheel / r

        # ---------------- plant: AMT state machine (Fig. 5) ---------------------------------
        ams, veh, w_out, e_sync = amt.advance(ams, sh.gear_cmd, sig.t_gi, veh, w_out, locked, m_eff, ratios, p)
        S[S_E_SYNC_LOSS] += e_sync  # the synchroniser's and the clutch's impacts (below) as losses

        # ---------------- plant: dynamics (14)-(27) -----------------------------------------
        f_rl = road_load(veh.v, p.body.rl_a, p.body.rl_b, p.body.rl_c)
        engaged = ams.state == ENGAGED
        i_g, eta_g, kk = driveline.gear_terms(engaged, ams.gear, ratios, effs, p)
        cl, t_c, veh, e_lock = clutch.advance(cl, engaged, t_e, t_m, cap, veh, kk, eta_g, f_b, f_rl, m_eff, sig.t_gi, p)
        S[S_E_CLUTCH_LOSS] += e_lock
        locked = cl.state == LOCK
        veh0 = veh
        veh, a_v, t_c, t_gi, t_go, t_w, f_b_app = shaft.advance(veh, comp, engaged, locked, t_e, t_m, t_c, kk, i_g,
                                                                eta_g, f_b, f_rl, m_eff, S, P)

        # ---------------- plant: battery (8)-(11), RC branches and hysteresis (battery_rc.py) --
        p_el = motor_power(t_m, veh0.w_in, mp_x, mp_y, mp_z)
        p_term = -(p_el + p.battery.p_aux)
        # (10) with the V_oc (source voltage) and R of this step's SOC, already looked up for the HCU
        bat, i_b, u_b, u_r, i_eff, ocv = battery_rc.advance(bat, p_term, voc, r_d, r_c, rc_k, S, p,
                                                            b_soc, b_ocv, rc_soc, rc_r1c, rc_r1d, rc_r2c, rc_r2d)

        # ---------------- energy book-keeping (mid-step speeds) ---------------------------
        energy.book(S, p, mf, t_e, t_c, not locked, t_m, p_el, u_b, i_b, u_r, i_eff, ocv, engaged, i_g, t_gi,
                    t_go, t_w, f_b_app, f_rl, veh0.v, veh.v, veh0.w_e, veh.w_e, veh0.w_in, veh.w_in, r, veh.rel)
        cl = clutch_friction.warm(cl, th_b, th_gdt, S, p)
        # the values of this step the controllers and state machines read in the next
        sig = SignalsState((veh.w_in - veh0.w_in) / dt, t_gi, t_e, t_e_tgt, t_m_tgt, t_sum, brake_wheel)

        # ---------------- tracking statistics and the can-not-follow check (record.py) -------
        watch = record.follow(watch, S, cyc_v[k], veh.v, sh.phase == 0 and accel < 0.999, shift_done, p)
        if watch.follow_t > p.run.follow_time:
            record.failed(S, k, t, veh.v, cyc_v[k])
            return row

        # ---------------- record (record.write_row: the RECORD channels in their order) -------
        if k % decim == 0 and row < rec.shape[0]:
            record.write_row(
                rec[row], (thr_cmd, eng.thr, veh.w_e, t_e, mf, eng_mode, w_e_ref if eng_mode != ENG_THROTTLE else veh.w_e),
                (t_m_cmd, t_m, veh.w_in, p_el), (i_b, u_b, bat.soc, u_b * i_b),
                (cl_pos_cmd, cl.pos, veh.w_in, cl.state, t_c),
                (sh.gear_cmd, ams.gear, ams.state, veh.w_in, veh.w_in / i_g if comp and engaged else veh.v * i0 / r, t_go),
                (veh.v, f_b_app * r, veh.x, a_v), (accel, brake, cyc_v[k]),
                (t_dem, t_e_tgt, t_m_tgt, ENGINE_ONLY if (mode == HEV and abs(t_m_tgt) < 1.0) else mode, mu,
                 sh.phase, eng_st.phase))
            row += 1

    record.finish(S, kinetic_energy(veh, m_eff, j_in + j_m, j_e), veh.x, bat.soc, n_steps)
    return row

