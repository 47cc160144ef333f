"""The HCU's gearshift coordination (paper section 3.2): when to shift, and the three phases.

* A (``phase`` 1): the engine's and motor's torques ramp down (``ramp_down_time_s``) until
  the AMT can take the gear out;
* B (2): synchronisation: the motor (with the engine when the clutch stays locked) follows a
  speed reference to the new gear's input speed; an upshift may open the clutch
  (``upshift_clutch_open``), the engine then comes down in speed control;
* C (3): the set points ramp back up (``ramp_up_time_s``).

The gear comes from the energy-management strategy's request (``EmsOutput.gear``), taken
only outside a shift, outside clutch phases B/C and regeneration, after the minimum
interval, and never an upshift that would take a locked engine below idle.
"""

from __future__ import annotations

from hevval.sim._jit import kernel
from hevval.sim._records import params
from hevval.sim._records import ShiftState  # the coordination's memory (hevval/sim/spec.py STATES)
from hevval.sim.hcu.coordination import ramp_down, ramp_up, sync_reference
from hevval.sim.hcu.modes import HEV, REGEN
from hevval.sim.layout import S_N_SHIFTS, S_SHIFT_TIME_SUM, S_SYNC_TIME_SUM
from hevval.sim.states import ENGAGED, LOCK, SPEED_TEST


@kernel
def step(sh, t, v, v_ref, gear, amt_state, cl_state, cl_phase, mode, g_req, w_in, w_idle, t_e_prev, t_m,
         brake, t_dem, t_e_tgt, t_m_tgt, brake_wheel, t_m_lo, t_m_hi, t_m_lo_b, t_m_hi_b, t_e_max, g_drv,
         te_tgt_prev, tm_tgt_prev, ratios, effs, S, P):
    """One step: (state, engine and motor targets [N m], wheel brake torque [N m], engine speed
    control on, its reference [rad/s] and feed-forward [N m], a shift ended this step).
    The shift statistics go into ``S``."""
    p = params(P)
    dt = p.run.dt
    i0, eta0 = p.driveline.i0, p.driveline.eta0
    j_e, j_in, j_m = p.engine.j_e, p.driveline.j_in, p.motor.j_m
    phase, tau, t_start, te0, tm0 = sh.phase, sh.tau, sh.t_start, sh.te0, sh.tm0
    sync_w0, sync_dur, sync_t_start = sh.sync_w0, sh.sync_dur, sh.sync_t_start
    clutch_open, last_t, gear_cmd = sh.clutch_open, sh.last_t, sh.gear_cmd
    w_out = v * i0 / p.body.wheel_radius
    if phase == 0 and cl_phase <= 1 and mode != REGEN and t - last_t >= p.hcu.shift_interval:
        g_new = gear
        if v < p.hcu.v_standstill and v_ref < p.hcu.v_standstill and gear != 1:
            g_new = 1
        elif v >= p.hcu.v_standstill and amt_state == ENGAGED:
            g_new = g_req
            if cl_state == LOCK and g_new > gear and w_in * ratios[g_new - 1] / ratios[gear - 1] < 1.05 * w_idle:
                g_new = gear
        if g_new != gear and amt_state == ENGAGED:
            gear_cmd = g_new
            phase = 1
            tau = 0.0
            t_start = t
            clutch_open = False
            # phase A ramps from the torques the shafts carry now
            te0 = max(t_e_prev, 0.0) if cl_state == LOCK else 0.0
            tm0 = t_m
    speed_mode = False
    w_e_ref = w_idle
    spd_ff = 0.0
    done = False
    if phase == 1:
        f = ramp_down(tau, p.hcu.ramp_down)
        t_e_tgt = f * te0
        t_m_tgt = f * tm0
        brake_wheel = brake * p.body.brake_max
        if amt_state != ENGAGED:
            phase = 2
            tau = 0.0
            sync_w0 = w_in
            sync_t_start = t
            w_tgt = ratios[gear_cmd - 1] * w_out
            # an upshift opens the clutch for the synchronisation (the motor then moves only the
            # input shaft; the engine comes down in speed control and re-engages by slipping)
            clutch_open = p.hcu.upshift_clutch_open > 0.0 and w_tgt < w_in
            j_sync = j_in + j_m + (j_e if (cl_state == LOCK and not clutch_open) else 0.0)
            # a reference the motor (plus the engine's drag or torque when locked) can follow
            t_avail = 0.85 * (t_m_hi if w_tgt > w_in else -t_m_lo) + (40.0 if j_sync > j_in + j_m else 0.0)
            sync_dur = max(p.hcu.sync_time, 1.15 * j_sync * abs(w_tgt - w_in) / max(t_avail, 1.0))
    elif phase == 2:
        if v < p.hcu.v_standstill and gear_cmd != 1:
            gear_cmd = 1  # the vehicle stopped during the shift: go for the launch gear
        w_tgt = ratios[gear_cmd - 1] * w_out
        w_ref, dw_ref = sync_reference(sync_w0, w_tgt, tau, sync_dur)
        j_sync = j_in + j_m + (j_e if cl_state == LOCK else 0.0)
        if clutch_open:
            speed_mode = True
            w_e_ref = max(w_tgt, w_idle)
        t_m_tgt = j_sync * dw_ref + p.hcu.sync_kp * (w_ref - w_in)
        t_m_tgt = min(max(t_m_tgt, t_m_lo), t_m_hi)
        t_e_tgt = 0.0
        if amt_state == SPEED_TEST:
            # in the window: hold the speed with the motor alone and let the engine's torque
            # fall to zero, so the gear engages without a torque step at the output
            t_m_tgt = min(max(p.hcu.sync_kp * (w_tgt - w_in), t_m_lo), t_m_hi)
        elif cl_state == LOCK:
            speed_mode = True
            w_e_ref = max(w_ref, w_idle)
        brake_wheel = brake * p.body.brake_max
        if amt_state == ENGAGED:
            S[S_SYNC_TIME_SUM] += t - sync_t_start
            phase = 3
            tau = 0.0
    elif phase == 3:
        f = ramp_up(tau, p.hcu.ramp_up)
        if mode == REGEN:
            # the regeneration not yet ramped in is braked mechanically
            brake_wheel += (1.0 - f) * (-t_m_tgt) * ratios[g_drv - 1] * i0 / (effs[g_drv - 1] * eta0)
            t_m_tgt = f * t_m_tgt
        else:
            if cl_state != LOCK and mode == HEV:
                # the engine is not connected yet (a clutch-open upshift): the motor ramps to
                # what it can deliver of the demand, which the clutch engagement then takes over
                t_m_tgt = min(max(t_dem, t_m_lo_b), t_m_hi_b)
                t_e_tgt = 0.0
            t_e_tgt = f * t_e_tgt
            t_m_tgt = f * t_m_tgt
        if f >= 1.0:
            phase = 0
            last_t = t
            S[S_N_SHIFTS] += 1.0
            S[S_SHIFT_TIME_SUM] += t - t_start
            done = True
    if phase == 1 or phase == 3:
        # inside phases A and C no set point moves faster than the ramps, whatever the driver does
        rate_m = max(t_m_hi, -t_m_lo) * dt / min(p.hcu.ramp_down, p.hcu.ramp_up)
        rate_e = t_e_max * dt / min(p.hcu.ramp_down, p.hcu.ramp_up)
        t_m_tgt = min(max(t_m_tgt, tm_tgt_prev - rate_m), tm_tgt_prev + rate_m)
        t_e_tgt = min(max(t_e_tgt, te_tgt_prev - rate_e), te_tgt_prev + rate_e)
    if phase != 0:
        tau += dt
    sh = ShiftState(phase, tau, t_start, te0, tm0, sync_w0, sync_dur, sync_t_start, clutch_open, last_t, gear_cmd)
    return sh, t_e_tgt, t_m_tgt, brake_wheel, speed_mode, w_e_ref, spd_ff, done
