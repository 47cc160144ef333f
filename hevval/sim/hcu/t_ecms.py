"""Traditional ECMS, eq. (29): an exhaustive search over u = [gear, T_m] at every control step.

For each gear g the vehicle speed admits (input-shaft speed w_g = i_g w_out at most the
engine's maximum speed), the driver's demand, given as ``t_dem`` [N m] on the input shaft
in the gear ``g_ref``, is carried to gear g at the same wheel torque,
T_dem,g = t_dem i_ref E_ref / (i_g E_g) (E = gear efficiency; the final drive cancels),
and every candidate is priced with the Hamiltonian

    H = P_fuel(w_e, T_e) + mu P_batt(T_m),   P_batt = -V_oc eta_c(I) I  [W]

where I is the battery current (10) that delivers the bus power P_el(T_m, w_g) + P_aux
(motor map (6)-(7)) and eta_c(I) I the current that moves the SOC (11): the battery term
g of (29) is the SOC change in power units.  Candidates:

* EV: T_m = T_dem,g, clutch open, the engine idling (the paper's bus keeps it running),
  P_fuel = P_idle (the same in every gear, so EV is compared fairly with HEV);
* HEV: T_m on a grid of ``step`` N m (multiples of the step) within the motor's limits
  (4) and the battery's power limits (the same battery-limited limits as WL-ECMS, from
  :func:`hevval.sim.hcu.coordination.motor_torque_within_power`), plus the ends of the
  admissible range, T_e = T_dem,g - T_m in [0, T_e,max(w_e)] (T_m = 0 is the engine-only
  point); the engine needs w_g >= w_idle, or gear 1, where it launches slipping at idle.

A gear other than ``g_ref`` is taken only when its best H is lower than the best H of
``g_ref`` by more than ``gear_hyst`` |H_ref| (hysteresis against shift hunting).  The
result feeds the same mode hysteresis, dwell and gearshift phases as WL-ECMS in the loop.
"""

from __future__ import annotations

import math

from hevval.sim._jit import kernel
from hevval.sim._records import params
from hevval.sim.hcu.coordination import motor_torque_within_power
from hevval.sim.hcu.interface import EmsOutput, EmsState
from hevval.sim.hcu.modes import EV, HEV
from hevval.sim.hcu.shift import shift_decision
from hevval.sim.hcu.wl_ecms import threshold_mode
from hevval.sim.plant import fuel_rate, interp1, motor_limits, motor_power

#: motor-torque grid of the search [N m]: the fuel map's torque step (a finer grid changes
#: the fuel of a cycle by far less than the strategies differ; the study says by how much)
TORQUE_STEP = 10.0
#: another gear must beat the engaged one by this fraction of |H| (against shift hunting)
GEAR_HYSTERESIS = 0.05


@kernel
def battery_power(p_el, p_aux, voc, r_d, r_c, eta_c):
    """The SOC-moving battery power -V_oc eta_c(I) I [W] (+ discharging) for bus load ``p_el`` [W]."""
    p_term = -(p_el + p_aux)
    r = r_c if p_term > 0.0 else r_d
    i = (-voc + math.sqrt(max(voc * voc + 4.0 * r * p_term, 0.0))) / (2.0 * r)
    if i > 0.0:
        i *= eta_c
    return -voc * i


@kernel
def t_ecms_step(t_dem, g_ref, w_out, mu, voc, r_d, r_c, eta_c, p_dis, p_chg, p_aux, w_idle, w_emax, lhv,
                step, gear_hyst, fl_x, fl_max, fm_x, fm_y, fm_z, ml_x, ml_max, ml_min, mp_x, mp_y, mp_z,
                ratios, effs, only_ref):
    """Minimise (29) over gear x motor torque.  ``t_dem`` >= 0 [N m] on the input shaft in gear
    ``g_ref`` (1-based), ``w_out`` [rad/s] the gearbox output speed, ``mu`` [-], battery ``voc`` [V],
    ``r_d``/``r_c`` [ohm], power limits ``p_dis``/``p_chg`` [W] >= 0, ``step`` [N m];
    ``only_ref``: search gear ``g_ref`` alone (the split while a shift is pending).

    Returns (gear, hev, t_m, h): the gear, True for HEV (False: EV), the motor torque [N m]
    in that gear and the Hamiltonian [W].  If no gear can deliver the demand, the gear
    ``g_ref`` with the largest torque (HEV, motor at its limit)."""
    n = ratios.shape[0]
    p_idle = fuel_rate(0.0, w_idle, fm_x, fm_y, fm_z) * lhv
    e_ref = effs[g_ref - 1] if t_dem >= 0.0 else 1.0 / effs[g_ref - 1]
    best_h, best_g, best_hev, best_tm = 1e300, -1, False, 0.0
    ref_h, ref_hev, ref_tm = 1e300, False, 0.0
    for g in range(1, n + 1):
        w = ratios[g - 1] * w_out
        if w > w_emax or (only_ref and g != g_ref):
            continue
        e_g = effs[g - 1] if t_dem >= 0.0 else 1.0 / effs[g - 1]
        td = t_dem * ratios[g_ref - 1] * e_ref / (ratios[g - 1] * e_g)
        t_lo, t_hi = motor_limits(w, ml_x, ml_max, ml_min)
        hi_b = motor_torque_within_power(t_hi, w, p_dis - p_aux, mp_x, mp_y, mp_z)
        lo_b = motor_torque_within_power(t_lo, w, -p_chg - p_aux, mp_x, mp_y, mp_z)
        g_h, g_hev, g_tm = 1e300, False, 0.0
        # EV
        if td <= hi_b:
            tm = max(td, lo_b)
            g_h = p_idle + mu * battery_power(motor_power(tm, w, mp_x, mp_y, mp_z), p_aux, voc, r_d, r_c, eta_c)
            g_tm = tm
        # HEV
        if w >= w_idle or g == 1:
            w_e = max(w, w_idle)
            te_max = interp1(fl_x, fl_max, w_e)
            a = max(lo_b, td - te_max)
            b = min(hi_b, td)
            if a <= b:
                k0 = math.ceil(a / step)
                k1 = math.floor(b / step)
                m = int(k1 - k0) + 1
                for j in range(-1, m + 1):
                    if j == -1:
                        tm = a
                    elif j == m:
                        tm = b
                    else:
                        tm = (k0 + j) * step
                    te = td - tm
                    h = (fuel_rate(te, w_e, fm_x, fm_y, fm_z) * lhv
                         + mu * battery_power(motor_power(tm, w, mp_x, mp_y, mp_z), p_aux, voc, r_d, r_c, eta_c))
                    if h < g_h:
                        g_h, g_hev, g_tm = h, True, tm
        if g == g_ref:
            ref_h, ref_hev, ref_tm = g_h, g_hev, g_tm
        if g_h < best_h:
            best_h, best_g, best_hev, best_tm = g_h, g, g_hev, g_tm
    if best_g < 0:
        w = ratios[g_ref - 1] * w_out
        t_lo, t_hi = motor_limits(w, ml_x, ml_max, ml_min)
        return g_ref, True, motor_torque_within_power(t_hi, w, p_dis - p_aux, mp_x, mp_y, mp_z), 1e300
    if ref_h < 1e299 and best_g != g_ref and best_h > ref_h - gear_hyst * abs(ref_h):
        return g_ref, ref_hev, ref_tm, ref_h
    return best_g, best_hev, best_tm, best_h


@kernel
def _step(inp, st, P, maps, regulated):
    p = params(P)  # a call, not inlined: the record is opened here (only the fields read are loaded)
    g = inp.gear
    want_hev = st.mode == HEV
    t_m_c = inp.t_dem
    if g >= 1 and inp.accel > 0.0:
        w_out = inp.v * p.driveline.i0 / p.body.wheel_radius
        p_dis, p_chg = max(inp.p_dis, 0.0), max(inp.p_chg, 0.0)
        g_best = g
        if regulated:
            g_best = shift_decision(g, inp.w_in, inp.accel, maps.sh_p, maps.sh_up, maps.sh_dn, maps.ratios,
                                    p.engine.w_emax)
        else:
            g_best, want_hev, t_m_c, _h = t_ecms_step(
                inp.t_dem, g, w_out, inp.mu, inp.voc, inp.r_dis, inp.r_chg, p.battery.eta_c, p_dis, p_chg,
                p.battery.p_aux, p.engine.w_idle, p.engine.w_emax, p.engine.lhv, TORQUE_STEP, GEAR_HYSTERESIS,
                maps.fl_x, maps.fl_max,
                maps.fm_x, maps.fm_y, maps.fm_z, maps.ml_x, maps.ml_max, maps.ml_min, maps.mp_x, maps.mp_y,
                maps.mp_z, maps.ratios, maps.effs, False)
        if regulated or g_best != g:
            _g, want_hev, t_m_c, _h = t_ecms_step(
                inp.t_dem, g, w_out, inp.mu, inp.voc, inp.r_dis, inp.r_chg, p.battery.eta_c, p_dis, p_chg,
                p.battery.p_aux, p.engine.w_idle, p.engine.w_emax, p.engine.lhv, TORQUE_STEP, GEAR_HYSTERESIS,
                maps.fl_x, maps.fl_max,
                maps.fm_x, maps.fm_y, maps.fm_z, maps.ml_x, maps.ml_max, maps.ml_min, maps.mp_x, maps.mp_y,
                maps.mp_z, maps.ratios, maps.effs, True)
        g = g_best
    t_star = 0.0 if want_hev else inp.t_dem / (1.0 - p.hcu.dem_hyst) + 10.0
    mode, mode_t = threshold_mode(st.mode, st.mode_t, inp, t_star, P)
    t_e = 0.0
    t_m = 0.0
    if mode == HEV:
        t_m = min(max(t_m_c, inp.t_m_lo), inp.t_m_hi)
        t_e = min(max(inp.t_dem - t_m, 0.0), inp.t_e_max)
        t_m = min(max(inp.t_dem - t_e, inp.t_m_lo), inp.t_m_hi)
    elif mode == EV:
        t_m = min(max(inp.t_dem, inp.t_m_lo), inp.t_m_hi)
    return EmsOutput(mode, t_e, t_m, g), EmsState(mode, mode_t, st.mem0, st.mem1)


@kernel
def step(inp, st, P, maps):
    """One T-ECMS step behind the strategy interface (:mod:`hevval.sim.hcu.interface`):
    (:class:`EmsOutput`, :class:`EmsState`).

    The search (:func:`t_ecms_step`) decides EV or HEV, the gear and the split; the mode
    then passes WL-ECMS's hysteresis and dwell (:func:`hevval.sim.hcu.wl_ecms.threshold_mode`,
    fed with a threshold of 0 when the search chose HEV and above the demand when it
    chose EV), so T-ECMS changes mode no more often than WL-ECMS may.  While another gear
    is asked for (the loop shifts only when it may), the split is the best of the engaged
    gear.  In neutral (inside a shift) no search is made: the shift phases own the torques."""
    return _step(inp, st, P, maps, False)


@kernel
def step_regulated(inp, st, P, maps):
    """T-ECMS held to the regulated shift map (``t-ecms-map``): the gear as WL-ECMS chooses it
    (:func:`hevval.sim.hcu.shift.shift_decision`), mode and split by the search in that gear.
    Against :func:`step` it separates what T-ECMS gains by its gears from what by its split."""
    return _step(inp, st, P, maps, True)
