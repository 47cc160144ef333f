"""AMT component: the gearbox state machine of the paper's Fig. 5 (engaged -> neutral ->
speed testing -> engaged) and the synchroniser's engagement, eqs. (16)-(22)."""

from __future__ import annotations

from hevval.sim._jit import component
from hevval.sim._records import AmtState, VehicleState
from hevval.sim.states import ENGAGED, NEUTRAL, SPEED_TEST


@component
def step(amt_state, gear, gear_cmd, t_gi_prev, w_in, w_out, v, w_e, speedtest_t, cl_locked, m_eff, ratios, p):
    """One step of Fig. 5.  Engaged: the gear comes out once a new gear is commanded and the
    gearbox input torque ``t_gi_prev`` [N m] is below the disengage threshold.  Neutral: speed
    testing starts when the input shaft is within the synchronisation window of the target gear's
    speed; engaged after the minimum speed-testing time inside it.  At engagement the
    synchroniser absorbs the remaining speed difference: a plastic impact of the input shaft
    (with the engine when the clutch is locked) with the vehicle reflected through the new gear,
    momentum kept.  Returns (state, gear (0 in neutral), speed-testing time [s], w_in [rad/s],
    V [m/s], w_out [rad/s], w_e [rad/s], the synchroniser's loss [J]).  With the compliant
    driveline (:mod:`hevval.sim.shaft`) the gear engages without a snap: the speed difference
    becomes the shaft's relative speed."""
    e_sync = 0.0
    if amt_state == ENGAGED:
        if gear_cmd != gear and abs(t_gi_prev) < p.amt.t_dis:
            amt_state = NEUTRAL
            gear = 0
    else:
        w_tgt = ratios[gear_cmd - 1] * w_out
        inside = abs(w_in - w_tgt) < p.amt.w_sync
        if amt_state == NEUTRAL and inside:
            amt_state = SPEED_TEST
            speedtest_t = 0.0
        elif amt_state == SPEED_TEST:
            if not inside:
                amt_state = NEUTRAL
            else:
                speedtest_t += p.run.dt
                if speedtest_t >= p.amt.t_speedtest:
                    amt_state = ENGAGED
                    gear = gear_cmd
                if amt_state == ENGAGED and p.driveline.drv_compliant == 0.0:  # compliant: no snap (shaft.py)
                    i0, r = p.driveline.i0, p.body.wheel_radius
                    j_up = p.driveline.j_in + p.motor.j_m + (p.engine.j_e if cl_locked else 0.0)
                    kk_new = ratios[gear_cmd - 1] * i0 / r
                    j_v = m_eff / (kk_new * kk_new)
                    w_c = (j_up * w_in + j_v * w_tgt) / (j_up + j_v)
                    e_sync = 0.5 * j_up * j_v / (j_up + j_v) * (w_in - w_tgt) ** 2
                    w_in = w_c
                    v = w_c / kk_new
                    w_out = v * i0 / r
                    if cl_locked:
                        w_e = w_c
    return amt_state, gear, speedtest_t, w_in, v, w_out, w_e, e_sync


@component
def advance(ams, gear_cmd, t_gi_prev, veh, w_out, cl_locked, m_eff, ratios, p):
    """:func:`step` over the records: the AMT's state ``ams`` (:class:`~hevval.sim._records.AmtState`)
    and the vehicle's ``veh`` (:class:`~hevval.sim._records.VehicleState`) after the step, the
    gearbox output speed [rad/s] and the synchroniser's loss [J]."""
    state, gear, t_st, w_in, v, w_out, w_e, e_sync = step(ams.state, ams.gear, gear_cmd, t_gi_prev, veh.w_in, w_out,
                                                          veh.v, veh.w_e, ams.speedtest_t, cl_locked, m_eff, ratios, p)
    return AmtState(state, gear, t_st), VehicleState(v, veh.x, w_in, w_e, veh.twist, veh.rel), w_out, e_sync
