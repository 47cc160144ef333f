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
from hevval.sim._records import (AmtState, BatteryState, ClutchState, DriverState, EngineState, MotorState,
                                 SignalsState, VehicleState, WatchState, params)
from hevval.sim.hcu import controller
from hevval.sim.hcu.controller import HcuInput
from hevval.sim.hcu.interface import StrategyMaps
from hevval.sim.layout import *  # noqa: F403  (index constants)
from hevval.sim.engine import ENG_THROTTLE
from hevval.sim.plant import motor_power, road_load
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
    drv = DriverState(0.0)
    hcu = controller.initial_state()  # EV, no shift (first gear commanded), no engagement
    sig = SignalsState(0.0, 0.0, 0.0)
    watch = WatchState(0.0, 0.0)
    S[S_KE0] = kinetic_energy(veh, m_eff, j_in + j_m, j_e)
    row = 0
    for k in range(n_steps):
        t = k * dt
        v, w_in, w_e = veh.v, veh.w_in, veh.w_e
        gear, engaged = ams.gear, ams.state == ENGAGED
        locked = cl.state == LOCK
        # ---------------- cycle and driver (the HCU's envelope gives the driver's feed-forward) ----
        g_drv = gear if engaged else hcu.shift.gear_cmd
        env = controller.envelope(w_in, maps, p)
        accel, brake, drv = driver.step(drv, ref_v[k], ref_a[k], v, m_eff, ratios[g_drv - 1] * i0,
                                        effs[g_drv - 1] * eta0, env[0] + env[2], p)

        # ---------------- HCU: the device under test, from the bus signals (hcu/controller.py) ----
        # the BMS: open-circuit voltage, resistances and power limits at this state (8)-(9)
        voc, r_d, r_c, p_dis, p_chg = battery_rc.limits(bat, p, b_soc, b_ocv, b_rd, b_rc)
        hcu_in = HcuInput(t, accel, brake, v, ref_v[k], w_in, w_e, sig.a_in, gear, ams.state, cl.state, bat.soc,
                          voc, r_d, r_c, p_dis, p_chg, sig.t_e, mot.t_m)
        cmd, hcu = controller.step(hcu, hcu_in, env, sid, maps, c_x, c_t, S, P, p)
        t_e_max, t_m_lo, t_m_hi = env

        # ---------------- plant: engine ECU (1), transport delay, engine (2)-(3) ----------------
        eng, thr_cmd, eng_mode, w_e_ref, t_e, mf = engine.advance(
            eng, cmd.eng_speed_mode, locked, w_e, cmd.w_e_ref, cmd.spd_ff, cmd.t_e, t_e_max, eng_buf, eng_ring, a_thr, p,
            fl_x, fl_max, fl_mot, fm_x, fm_y, fm_z)

        # ---------------- plant: motor (4)-(5), clutch actuator (12)-(13), brake ----------
        mot = motor.step(mot, cmd.t_m, t_m_lo, t_m_hi, a_m)
        t_m = mot.t_m
        cl, cap = clutch.actuate(cl, cmd.cl_pos, a_c, c_x, c_t, cl_fric, w_e - w_in, p)
        f_b = cmd.brake / r

        # ---------------- plant: AMT state machine (Fig. 5) ---------------------------------
        w_out = v * i0 / r
        ams, veh, w_out, e_sync = amt.advance(ams, cmd.gear_cmd, sig.t_gi, veh, w_out, locked, m_eff, ratios, p)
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
        sig = SignalsState((veh.w_in - veh0.w_in) / dt, t_gi, t_e)

        # ---------------- tracking statistics and the can-not-follow check (record.py) -------
        watch = record.follow(watch, S, cyc_v[k], veh.v, cmd.shift_phase == 0 and accel < 0.999, cmd.shift_done, p)
        if watch.follow_t > p.run.follow_time:
            record.failed(S, k, t, veh.v, cyc_v[k])
            return row

        # ---------------- record (record.write_row: the RECORD channels in their order) -------
        if k % decim == 0 and row < rec.shape[0]:
            record.write_row(
                rec[row], (thr_cmd, eng.thr, veh.w_e, t_e, mf, eng_mode, w_e_ref if eng_mode != ENG_THROTTLE else veh.w_e),
                (cmd.t_m, t_m, veh.w_in, p_el), (i_b, u_b, bat.soc, u_b * i_b),
                (cmd.cl_pos, cl.pos, veh.w_in, cl.state, t_c),
                (cmd.gear_cmd, ams.gear, ams.state, veh.w_in, veh.w_in / i_g if comp and engaged else veh.v * i0 / r, t_go),
                (veh.v, f_b_app * r, veh.x, a_v), (accel, brake, cyc_v[k]),
                (cmd.t_dem, cmd.t_e, cmd.t_m_target, cmd.mode, cmd.mu, cmd.shift_phase, cmd.engage_phase))
            row += 1

    record.finish(S, kinetic_energy(veh, m_eff, j_in + j_m, j_e), veh.x, bat.soc, n_steps)
    return row

