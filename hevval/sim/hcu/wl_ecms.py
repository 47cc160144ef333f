"""WL-ECMS, the explicit ECMS of the reference bus (paper eq. (30); tables in :mod:`hevval.sim.hcu.ecms`).

One step: the mode by the threshold T*_dem(mu, w) with hysteresis and dwell
(:func:`threshold_mode`, which other strategies may reuse), the split of HEV
from T*_m,HEV(mu, w), and the gear of the regulated shift map
(:func:`hevval.sim.hcu.shift.shift_decision`, the paper's Fig. 7 lines).
"""

from __future__ import annotations

from hevval.sim._jit import kernel
from hevval.sim._records import params
from hevval.sim.hcu.interface import EmsOutput, EmsState
from hevval.sim.hcu.modes import ENGINE_ONLY, EV, HEV, REGEN
from hevval.sim.hcu.shift import shift_decision
from hevval.sim.plant import interp2_pair


@kernel
def threshold_mode(mode, mode_t, inp, t_star, P):
    """EV / HEV / REGEN after this step, and the time in it [s], from the last ``mode`` held for
    ``mode_t`` [s], the step's :class:`~hevval.sim.hcu.interface.EmsInput` and the EV threshold
    ``t_star`` [N m] at the input shaft (T*_dem of (30) for WL-ECMS).

    HEV needs the demand above t_star (1 + h) + 5 N m (or the motor at its limit), EV below
    t_star (1 - h); a change between EV and HEV waits ``mode_dwell_s`` unless the motor cannot
    carry the demand.  A released accelerator while moving is regeneration; leaving it needs a
    clear press (3x the threshold) so a pedal hovering at the threshold does not chatter."""
    p = params(P)  # a call, not inlined: the record is opened here (only the fields read are loaded)
    mode_t += inp.dt
    braking = inp.accel < p.driver.regen_pedal * (3.0 if mode == REGEN else 1.0) and inp.v > 0.3
    new_mode = mode
    if braking:
        new_mode = REGEN
    elif inp.accel <= 0.0:
        new_mode = EV
    else:
        t_dem = inp.t_dem
        want_hev = t_dem > t_star * (1.0 + p.hcu.dem_hyst) + 5.0 or t_dem > 0.98 * inp.t_m_hi
        want_ev = t_dem < t_star * (1.0 - p.hcu.dem_hyst) and t_dem < 0.9 * inp.t_m_hi
        if mode == REGEN:
            new_mode = HEV if want_hev else EV
        elif mode == EV and want_hev and (mode_t >= p.hcu.mode_dwell or t_dem > 0.98 * inp.t_m_hi):
            new_mode = HEV
        elif (mode == HEV or mode == ENGINE_ONLY) and want_ev and mode_t >= p.hcu.mode_dwell:
            new_mode = EV
    if new_mode == ENGINE_ONLY:
        new_mode = HEV
    if (new_mode == HEV) != (mode == HEV or mode == ENGINE_ONLY) or (new_mode == REGEN) != (mode == REGEN):
        mode_t = 0.0
    return new_mode, mode_t


@kernel
def step(inp, st, P, maps):
    """One WL-ECMS step: (:class:`EmsOutput`, :class:`EmsState`) from the step's input and state."""
    p = params(P)  # a call, not inlined: the record is opened here (only the fields read are loaded)
    w_tab = max(inp.w_in, p.engine.w_idle)
    t_star, t_mh = interp2_pair(maps.e_mu, maps.e_w, maps.e_tdem, maps.e_tmh, inp.mu, w_tab)
    mode, mode_t = threshold_mode(st.mode, st.mode_t, inp, t_star, P)
    t_e = 0.0
    t_m = 0.0
    if mode == HEV:  # (30): the motor at T*_m,HEV, the engine the rest, the motor what the engine cannot
        t_m = min(max(t_mh, inp.t_m_lo), inp.t_m_hi)
        t_e = min(max(inp.t_dem - t_m, 0.0), inp.t_e_max)
        t_m = min(max(inp.t_dem - t_e, inp.t_m_lo), inp.t_m_hi)
    elif mode == EV:
        t_m = min(max(inp.t_dem, inp.t_m_lo), inp.t_m_hi)
    gear = inp.gear
    if gear >= 1:
        gear = shift_decision(gear, inp.w_in, inp.accel, maps.sh_p, maps.sh_up, maps.sh_dn, maps.ratios,
                              p.engine.w_emax)
    return EmsOutput(mode, t_e, t_m, gear), EmsState(mode, mode_t, st.mem0, st.mem1)
