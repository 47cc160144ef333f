"""The hybrid control unit as one device: what it reads, what it commands, one step.

On the paper's bench (section 4.2.2) the HCU is a microprocessor on the CAN bus: it reads the
pedals, the speeds, the AMT's and the clutch's states, the battery management system's state
of charge and power limits and the engine ECU's torque, and it commands the engine (a torque
request, or speed control with a reference), the motor (a torque request), the clutch
actuator (a position), the AMT (a gear) and the friction brake.  This module is that
boundary.  The simulator's loop (:func:`hevval.sim.loop.run_loop`) calls :func:`step` once per
step between its plant components; the emulated bench drives its own, independent plant with
the same :func:`step`, as a real bench drives the controller under test.

Inside, in the paper's order:

* the driver's demand at the gearbox input, accelerator x (T_e,max + T_m,max);
* the equivalence factor's PI adaptation, eq. (31) (:func:`hevval.sim.hcu.strategy.equivalence_factor`);
* the motor's range within its envelope, eq. (4), and the battery's power limits
  (:func:`hevval.sim.hcu.coordination.motor_limits_within_battery`);
* the energy management (pluggable; ECMS eq. (29), its explicit Willans-line form eq. (30),
  the rule strategy: :func:`hevval.sim.hcu.strategy.ems_step`);
* regenerative-braking blending (section 3.1.2, :func:`hevval.sim.hcu.braking.blend`);
* the shift map and the gearshift's three phases (section 3.2, :mod:`hevval.sim.hcu.gearshift`);
* the clutch intention, eq. (28), and the engagement's three phases, eqs. (32)-(39)
  (section 3.3, :mod:`hevval.sim.hcu.engagement`);
* the anti-jerk and acceleration limits (:mod:`hevval.sim.hcu.antijerk`).

Everything is SI: torques [N m] at the gearbox input shaft (engine and motor share it when the
clutch is locked, paper Fig. 1), positive driving; the friction brake's torque [N m] at the
wheels; speeds [rad/s], vehicle speed [m/s]; the battery's power limits [W] (>= 0 when usable)
and its sign convention that of eq. (10) (positive charging).

The HCU's knowledge of its components (full-load curve, motor envelope and power map, gear
ratios and efficiencies, the clutch's torque curve, the strategy tables) comes from the
vehicle it was calibrated for (:class:`~hevval.sim.hcu.interface.StrategyMaps`, ``c_x``/``c_t``,
``P``), never from the plant it drives.

References
----------
Modeling and Control Strategy Development of a Parallel Hybrid Electric Bus (the paper):
sections 3.1-3.3, eqs. (28)-(39), Figs. 6, 10 and 11.
"""

from __future__ import annotations

from collections import namedtuple

from hevval.sim._jit import component
from hevval.sim._records import EngagementState, MuState, SetpointsState, ShiftState
from hevval.sim.hcu import antijerk, braking, engagement, gearshift, strategy
from hevval.sim.hcu.coordination import motor_limits_within_battery
from hevval.sim.hcu.interface import EmsInput, EmsState
from hevval.sim.hcu.modes import ENGINE_ONLY, EV, HEV
from hevval.sim.plant import interp1, motor_limits
from hevval.sim.states import ENGAGED, LOCK

#: What the HCU reads in one step (the bus signals of a real bench, all SI):
#:
#: * ``t`` [s]: the HCU's clock; ``accel``, ``brake`` [0..1]: the pedals;
#: * ``v`` [m/s]: vehicle speed; ``v_target`` [m/s]: the speed the driver aims at (the bench
#:   automation's cycle reference; it keeps the launch gear while a stop is about to end);
#: * ``w_in`` [rad/s]: gearbox input-shaft (motor) speed; ``w_e`` [rad/s]: engine speed;
#:   ``a_in`` [rad/s^2]: the input shaft's acceleration (the speed's last difference);
#: * ``gear``: the AMT's engaged gear (1..N); ``amt_state``: ENGAGED, NEUTRAL or SPEED_TEST
#:   (:mod:`hevval.sim.states`); ``cl_state``: the clutch's OPEN, SLIP or LOCK;
#: * ``soc`` [-]; ``voc`` [V], ``r_dis``, ``r_chg`` [ohm]: the BMS's open-circuit voltage and
#:   resistances at this SOC (eqs. (8)-(9)); ``p_dis``, ``p_chg`` [W]: its power limits;
#: * ``t_e`` [N m]: the engine ECU's torque; ``t_m`` [N m]: the motor controller's torque.
HcuInput = namedtuple("HcuInput", ["t", "accel", "brake", "v", "v_target", "w_in", "w_e", "a_in", "gear",
                                   "amt_state", "cl_state", "soc", "voc", "r_dis", "r_chg", "p_dis", "p_chg",
                                   "t_e", "t_m"])

#: What the HCU commands in one step:
#:
#: * ``t_e`` [N m]: the engine's torque request; ``eng_speed_mode``: speed control instead,
#:   to ``w_e_ref`` [rad/s] with the feed-forward ``spd_ff`` [N m] (the ECU's PI, eq. (1));
#: * ``t_m`` [N m]: the motor's torque request, within the battery's limits (the HCU never asks
#:   beyond the pack's power limits); ``brake`` [N m]: the friction brake at the wheels;
#: * ``cl_pos`` [rad]: the clutch actuator's position command (eq. (12)); ``gear_cmd``: the gear;
#: * for the record: ``t_dem`` [N m] the driver's demand, ``t_m_target`` [N m] the motor's set point
#:   before the battery's limits, ``mode`` (EV, HEV, REGEN or
#:   ENGINE_ONLY for a hybrid mode without motor torque), ``mu`` [-] the equivalence factor,
#:   ``shift_phase`` and ``engage_phase`` (0 none, 1-3 = A-C), ``shift_done`` (a shift ended).
HcuCommand = namedtuple("HcuCommand", ["t_e", "eng_speed_mode", "w_e_ref", "spd_ff", "t_m", "brake", "cl_pos",
                                       "gear_cmd", "t_dem", "t_m_target", "mode", "mu", "shift_phase",
                                       "engage_phase", "shift_done"])

#: The HCU's memory from step to step: the equivalence factor's integrator, the energy
#: management's, the gearshift's and the engagement's states, and its own last set points.
HcuState = namedtuple("HcuState", ["mu", "ems", "shift", "engagement", "last"])


@component
def initial_state():
    """The state the HCU starts a run in: EV, no shift (first gear commanded), no engagement."""
    return HcuState(MuState(0.0), EmsState(EV, 0.0, 0.0, 0.0),
                    ShiftState(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.0, False, -1e9, 1),
                    engagement.IDLE, SetpointsState(0.0, 0.0, 0.0, 0.0))


@component
def envelope(w_in, maps, p):
    """(engine full load [N m] at max(w_in, w_idle), motor's lower and upper torque [N m] at
    ``w_in``, eq. (4)) as the HCU's own maps give them.  The simulator's driver reads the same
    envelope for its feed-forward, so the loop looks it up once and hands it to :func:`step`."""
    t_m_lo, t_m_hi = motor_limits(w_in, maps.ml_x, maps.ml_max, maps.ml_min)
    t_e_max = interp1(maps.fl_x, maps.fl_max, min(max(w_in, p.engine.w_idle), p.engine.w_emax))
    return t_e_max, t_m_lo, t_m_hi


@component
def step(st, inp, env, sid, maps, c_x, c_t, S, P, p):
    """One step of the HCU: (:data:`HcuCommand`, the new :data:`HcuState`).

    ``st``: the HCU's state; ``inp``: the :data:`HcuInput` it reads; ``env``: its
    :func:`envelope` at ``inp.w_in``; ``sid``: the energy-management strategy's id
    (:data:`hevval.sim.hcu.registry.STRATEGIES`); ``maps``, ``c_x``, ``c_t``: its tables (the
    strategy maps, the clutch's position-torque curve); ``S``: the accumulators the shift and
    engagement statistics go into; ``P``/``p``: the parameter vector and its named record.
    """
    dt = p.run.dt
    t_e_max, t_m_lo, t_m_hi = env
    ratios, effs = maps.ratios, maps.effs
    sh, es, last = st.shift, st.engagement, st.last
    engaged = inp.amt_state == ENGAGED
    gear = inp.gear
    g_drv = gear if engaged else sh.gear_cmd  # the gear the driver feels

    # the driver's demand, eq. (31)'s factor and the battery-limited motor range
    t_dem = inp.accel * (t_e_max + t_m_hi)
    mu, mus = strategy.equivalence_factor(st.mu, inp.soc, p)
    t_m_lo_b, t_m_hi_b = motor_limits_within_battery(t_m_lo, t_m_hi, inp.w_in, inp.p_dis, inp.p_chg,
                                                     maps.mp_x, maps.mp_y, maps.mp_z, p)

    # energy management (pluggable, hcu/strategy.py), then the brake blending
    ems_in = EmsInput(t_dem, inp.accel, inp.v, inp.w_in, gear if engaged else 0, inp.soc, mu, t_e_max,
                      t_m_lo_b, t_m_hi_b, inp.p_dis, inp.p_chg, inp.voc, inp.r_dis, inp.r_chg, dt)
    ems_out, ems_st = strategy.ems_step(sid, ems_in, st.ems, P, maps)
    mode, t_e_tgt, t_m_tgt = ems_out.mode, ems_out.t_e, ems_out.t_m
    t_m_tgt, brake_wheel = braking.blend(mode, inp.accel, inp.brake, inp.v, t_m_tgt, t_m_lo_b, inp.amt_state,
                                         sh.phase, ratios[g_drv - 1], effs[g_drv - 1], p)

    # the shift map and the gearshift's phases (section 3.2)
    sh, t_e_tgt, t_m_tgt, brake_wheel, eng_speed_mode, w_e_ref, spd_ff, shift_done = gearshift.step(
        sh, inp.t, inp.v, inp.v_target, gear, inp.amt_state, inp.cl_state, es.phase, mode, ems_out.gear,
        inp.w_in, p.engine.w_idle, inp.t_e, inp.t_m, inp.brake, t_dem, t_e_tgt, t_m_tgt, brake_wheel, t_m_lo,
        t_m_hi, t_m_lo_b, t_m_hi_b, t_e_max, g_drv, last.te_tgt, last.tm_tgt, ratios, effs, S, P)

    # the clutch intention (28) and the engagement's phases (section 3.3)
    w_out = inp.v * p.driveline.i0 / p.body.wheel_radius
    es, cl_pos, t_e_tgt, t_m_tgt, eng_speed_mode, w_e_ref, spd_ff, t_sum = engagement.step(
        es, sh, inp.t, mode, inp.cl_state, gear, inp.w_in, inp.w_e, w_out, last.te_tgt, inp.t_e, t_dem, t_e_tgt,
        t_m_tgt, t_m_lo_b, t_m_hi_b, eng_speed_mode, w_e_ref, spd_ff, inp.a_in, last.t_sum, maps, c_x, c_t, S, p)

    # the anti-jerk and acceleration limits
    t_e_tgt, t_m_tgt, t_sum, brake_wheel = antijerk.limit(
        t_e_tgt, t_m_tgt, t_sum, last.te_tgt, last.tm_tgt, brake_wheel, last.brake, gear if engaged else 0,
        sh.phase == 2, inp.cl_state == LOCK, es.phase == 2, inp.v, t_e_max, t_m_lo_b, t_m_hi_b,
        p.body.mass + p.body.wheel_inertia / (p.body.wheel_radius * p.body.wheel_radius), ratios, effs, p)

    rec_mode = ENGINE_ONLY if (mode == HEV and abs(t_m_tgt) < 1.0) else mode
    t_m_cmd = min(max(t_m_tgt, t_m_lo_b), t_m_hi_b)
    cmd = HcuCommand(t_e_tgt, eng_speed_mode, w_e_ref, spd_ff, t_m_cmd, brake_wheel, cl_pos, sh.gear_cmd, t_dem,
                     t_m_tgt, rec_mode, mu, sh.phase, es.phase, shift_done)
    return cmd, HcuState(mus, ems_st, sh, es, SetpointsState(t_e_tgt, t_m_tgt, t_sum, brake_wheel))
