"""Engine component: the ECU's idle and speed PIs (paper eq. (1)), the throttle lag and the
engine maps (2)-(3), with the true plant's transport delay (:mod:`hevval.sim.engine_delay`)
between them.  :func:`advance` is the component's step over its state record; :func:`ecu` and
:func:`step` are its two halves.  Torque twins in :mod:`hevval.sim.plant`."""

from __future__ import annotations

from hevval.sim import engine_delay
from hevval.sim._jit import component
from hevval.sim._records import EngineState
from hevval.sim.plant import engine_torque, fuel_rate, lag, throttle_for_torque

ENG_IDLE, ENG_THROTTLE, ENG_SPEED = 0, 1, 2


@component
def ecu(speed_mode, cl_locked, w_e, w_e_ref, spd_ff, t_e_tgt, t_e_max, w_idle, i_idle, i_spd, p,
        fl_x, fl_max, fl_mot):
    """The throttle command (0..1) and the ECU's mode, eq. (1): speed control towards ``w_e_ref``
    [rad/s] with feed-forward ``spd_ff`` [N m] when the HCU asks for it; idle control with the
    clutch not locked or below idle (a locked engine gets at least the HCU's target); else the
    torque target ``t_e_tgt``.  Returns (throttle command, mode, idle and speed PI integrators,
    the speed reference in force)."""
    dt = p.run.dt
    if speed_mode:
        ew_err = w_e_ref - w_e
        t_cmd = spd_ff + p.engine.spd_kp * ew_err + i_spd
        i_spd = min(max(i_spd + p.engine.spd_ki * ew_err * dt, -100.0), t_e_max)
        thr_cmd = throttle_for_torque(t_cmd, w_e, fl_x, fl_max, fl_mot)
        mode = ENG_SPEED
        i_idle = 0.0
    elif not cl_locked or w_e < w_idle:
        ew_err = w_idle - w_e
        t_idle = p.engine.idle_kp * ew_err + i_idle
        i_idle = min(max(i_idle + p.engine.idle_ki * ew_err * dt, -50.0), 300.0)
        t_cmd = t_idle if not cl_locked else max(t_idle, t_e_tgt)
        thr_cmd = throttle_for_torque(t_cmd, w_e, fl_x, fl_max, fl_mot)
        mode = ENG_IDLE
        i_spd = 0.0
        w_e_ref = w_idle
    else:
        thr_cmd = throttle_for_torque(t_e_tgt, w_e, fl_x, fl_max, fl_mot)
        mode = ENG_THROTTLE
        i_spd = 0.0
        i_idle = 0.0
    return thr_cmd, mode, i_idle, i_spd, w_e_ref


@component
def step(thr, thr_cmd, a_thr, w_e, fl_x, fl_max, fl_mot, fm_x, fm_y, fm_z):
    """Throttle after its first-order lag (factor ``a_thr`` = exp(-dt / tau)), the engine torque
    (2) [N m] and the fuel rate (3) [kg/s] at speed ``w_e`` [rad/s]."""
    thr = lag(thr, thr_cmd, a_thr)
    t_e = engine_torque(thr, w_e, fl_x, fl_max, fl_mot)
    return thr, t_e, fuel_rate(t_e, w_e, fm_x, fm_y, fm_z)


@component
def advance(es, speed_mode, cl_locked, w_e, w_e_ref, spd_ff, t_e_tgt, t_e_max, buf, ring, a_thr, p,
            fl_x, fl_max, fl_mot, fm_x, fm_y, fm_z):
    """One step of the engine from its state ``es`` (:class:`~hevval.sim._records.EngineState`):
    the ECU (:func:`ecu`, eq. (1)) commands the throttle, the command reaches the engine after the
    transport delay (the ring ``buf`` of length ``ring``, :mod:`hevval.sim.engine_delay`), and the
    lagged throttle gives the torque (2) and fuel rate (3) at ``w_e`` [rad/s].  Returns (state
    after, throttle command, ECU mode, speed reference in force [rad/s], torque [N m], fuel rate
    [kg/s])."""
    thr_cmd, mode, i_idle, i_spd, w_e_ref = ecu(speed_mode, cl_locked, w_e, w_e_ref, spd_ff, t_e_tgt, t_e_max,
                                                p.engine.w_idle, es.i_idle, es.i_spd, p, fl_x, fl_max, fl_mot)
    thr_delayed, ring_i = engine_delay.step(buf, ring, es.ring_i, thr_cmd)
    thr, t_e, mf = step(es.thr, thr_delayed, a_thr, w_e, fl_x, fl_max, fl_mot, fm_x, fm_y, fm_z)
    return EngineState(thr, i_idle, i_spd, ring_i), thr_cmd, mode, w_e_ref, t_e, mf
