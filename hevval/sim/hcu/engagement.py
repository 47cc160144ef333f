"""The HCU's clutch coordination (paper section 3.3 and eq. (28)): when the clutch closes,
opens or stays, and the three engagement phases.

* intention (28): closed in HEV; an engagement starts only where the engine can run at the
  clutch speed, or from the launch gear (slip launch); otherwise the shift map downshifts first;
* a gearshift keeps a locked clutch locked while the engine can run at the new gear's speed,
  and opens it otherwise (or when the shift synchronises with the clutch open);
* a locked clutch opens only once the engine's torque is ramped out (the anti-jerk limit
  does the ramp): opening under load would drop the engine's share at the wheels in one step;
* A (``phase`` 1): the clutch at its kiss point, the engine in speed control to
  max(w_idle, w_c), the motor drives;
* B (2): slip: the slip is steered to zero along s' = -s / tau_s through the engine's speed
  reference, the clutch torque ramps at a fixed rate towards the engine's share (36)-(37),
  the motor makes up the difference to the demand (38);
* C (3): from lock, the engine's torque ramps to the energy-management set point.

All torques [N m], speeds [rad/s], times [s]; the engagement statistics go into ``S``.
"""

from __future__ import annotations

import math

from hevval.sim._jit import component
from hevval.sim._records import EngagementState  # the coordination's memory (hevval/sim/spec.py STATES)
from hevval.sim.hcu.coordination import ramp_up
from hevval.sim.hcu.modes import HEV
from hevval.sim.layout import S_ENGAGE_TIME_SUM, S_LAUNCH_TIME_SUM, S_N_ENGAGEMENTS, S_N_LAUNCHES
from hevval.sim.plant import clutch_position_for_torque, interp1
from hevval.sim.states import LOCK

SLIP_MIN = 25.0 * math.pi / 30.0  # [rad/s] slip from which a launch's slip decays to locking

IDLE = EngagementState(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False)


@component
def step(es, sh, t, mode, cl_state, gear, w_in, w_e, w_out, te_tgt_prev, t_e_prev, t_dem, t_e_tgt, t_m_tgt,
         t_m_lo_b, t_m_hi_b, eng_speed_mode, w_e_ref, spd_ff, a_in_prev, t_sum_prev, maps, c_x, c_t, S, p):
    """One step: (state, clutch position command [rad], engine and motor targets [N m], engine
    speed control on, its reference [rad/s] and feed-forward [N m], the anti-jerk limiter's
    last powertrain torque [N m]).  ``sh`` is the gearshift coordination's state
    (:class:`hevval.sim.hcu.gearshift.ShiftState`), ``maps`` the HCU's tables
    (:class:`hevval.sim.hcu.interface.StrategyMaps`).  At most 30 arguments: a call with more
    is compiled as ``f(*args)``, which numba cannot inline."""
    dt = p.run.dt
    j_e = p.engine.j_e
    w_idle = p.engine.w_idle
    shift_phase, shift_open, gear_cmd = sh.phase, sh.clutch_open, sh.gear_cmd
    ratios, fl_x, fl_max, fl_mot = maps.ratios, maps.fl_x, maps.fl_max, maps.fl_mot
    phase, tau, t_start, tc, te0, s0, ramp_tc, launch = es
    want_closed = mode == HEV and (cl_state == LOCK or phase != 0 or gear == 1 or w_in >= w_idle)
    cl_pos_cmd = 0.0
    if shift_phase != 0:
        keep = (cl_state == LOCK and ratios[gear_cmd - 1] * w_out >= 1.02 * w_idle
                and w_e >= 0.95 * w_idle)
        if shift_open and shift_phase >= 2:
            keep = False
        cl_pos_cmd = p.clutch.x_max if keep else 0.0
        phase = 0
    elif not want_closed and cl_state == LOCK and te_tgt_prev > p.amt.t_dis and w_in >= 0.95 * w_idle:
        phase = 0
        cl_pos_cmd = p.clutch.x_max
        t_e_tgt = 0.0
    elif not want_closed:
        phase = 0
        cl_pos_cmd = 0.0
        if mode == HEV:  # HEV asked for but the clutch cannot close yet: the motor does what it can
            t_m_tgt = min(max(t_dem, t_m_lo_b), t_m_hi_b)
            t_e_tgt = 0.0
    elif cl_state == LOCK and phase == 0:
        cl_pos_cmd = p.clutch.x_max
        if w_in < 0.95 * w_idle:  # the engine would stall: open and drive electrically
            cl_pos_cmd = 0.0
            t_m_tgt = min(max(t_dem, t_m_lo_b), t_m_hi_b)
            t_e_tgt = 0.0
    else:
        if phase == 0:
            phase = 1
            tau = 0.0
            t_start = t
            tc = 0.0
            launch = w_in < w_idle
        w_e_ref = max(w_idle, w_in)
        if phase == 1:
            eng_speed_mode = True
            cl_pos_cmd = p.clutch.x_kiss
            t_m_tgt = min(max(t_dem, t_m_lo_b), t_m_hi_b)
            t_e_tgt = 0.0
            # an engine above the target may start slipping at once: the clutch load slows it
            if w_e > w_e_ref - p.hcu.cl_window and tau > 0.05:
                phase = 2
                tau = 0.0
                s0 = max(w_e - w_in, 0.0)
                ramp_tc = 0.0
        if phase == 2:
            eng_speed_mode = True
            # the engine speed reference is the clutch speed plus the decaying slip s (never
            # below idle), so at locking the engine already accelerates with the driveline and
            # the lock adds no torque step (held at w_idle - w_c while the idle speed limits the
            # reference, and at least SLIP_MIN there, so a launch also ends accelerating)
            s_next = s0 * math.exp(-dt / p.hcu.slip_tau)
            if w_in + s_next <= w_idle:
                s0 = max(w_idle - w_in, SLIP_MIN)
                dw_ref = 0.0
            else:
                s0 = s_next
                dw_ref = a_in_prev - s0 / p.hcu.slip_tau
            w_e_ref = max(w_idle, w_in + s0)
            # (36)-(37): the clutch torque ramps at a fixed rate towards the engine's share, and is
            # at least what slows an engine above the reference along it (an engine can only
            # brake with its motoring torque); it never rises faster than the ramp rate, also
            # when it brakes the engine: a step would reach the wheels as a jerk
            t_emax_now = interp1(fl_x, fl_max, w_e)
            tc_goal = min(max(t_e_tgt, 30.0), 0.9 * t_emax_now)
            ramp_tc = min(ramp_tc + p.hcu.cl_rate * dt, tc_goal)
            t_brake_e = interp1(fl_x, fl_mot, w_e) - j_e * dw_ref
            tc = min(max(ramp_tc, t_brake_e, 0.0), 0.9 * t_emax_now, tc + p.hcu.cl_rate * dt)
            spd_ff = tc + j_e * dw_ref
            cl_pos_cmd = clutch_position_for_torque(tc, c_x, c_t)
            # (38): the motor makes up the difference to the demand
            t_m_tgt = min(max(t_dem - tc, t_m_lo_b), t_m_hi_b)
            t_e_tgt = tc
            if cl_state == LOCK:
                # phase C starts from the torque the engine gives now (the clutch torque plus
                # what accelerated its own inertia), and the anti-jerk limit from the torque
                # the driveline received, now that the engine's inertia rides with it
                phase = 3
                tau = 0.0
                te0 = max(t_e_prev, 0.0)
                t_sum_prev += j_e * a_in_prev
        if phase == 3:
            cl_pos_cmd = p.clutch.x_max
            f = ramp_up(tau, p.hcu.cl_ramp)
            t_e_tgt = te0 + f * (t_e_tgt - te0)
            t_m_tgt = min(max(t_dem - t_e_tgt, t_m_lo_b), t_m_hi_b)
            if f >= 1.0:
                phase = 0
                S[S_N_ENGAGEMENTS] += 1.0
                S[S_ENGAGE_TIME_SUM] += t - t_start
                if launch:
                    S[S_N_LAUNCHES] += 1.0
                    S[S_LAUNCH_TIME_SUM] += t - t_start
        tau += dt
    return (EngagementState(phase, tau, t_start, tc, te0, s0, ramp_tc, launch), cl_pos_cmd, t_e_tgt, t_m_tgt,
            eng_speed_mode, w_e_ref, spd_ff, t_sum_prev)
