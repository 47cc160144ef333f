"""Rule-based baseline: load following with SOC feedback (issue 13, to show what ECMS buys).

The simplest sensible rule set for a charge-sustaining parallel hybrid, written over the
one knob the simulator already adapts for charge sustenance, the equivalence factor mu
(its PI adaptation (31) is the SOC feedback, its middle-point search the calibration):
with x = clip((mu - mu_min) / (mu_max - mu_min), 0, 1) (0: electric energy cheap,
1: dear),

* EV (clutch open, engine idling) while the demand is below T_ev = (1 - x) T_m,max,b;
* otherwise HEV, the engine following the demand plus a charging torque
  T_chg = x |T_m,min,b|: T_e = min(T_dem + T_chg, T_e,max), T_m = T_dem - T_e
  (negative: charging; positive where the engine is at full load: assist),

T_m,max,b and T_m,min,b being the motor's limits within the battery's power limits, as
for WL-ECMS.  No map of fuel or efficiency enters: the rule knows only torques.  A
thermostat (engine on below one SOC, off above another) was the alternative; load
following keeps the engine at higher torque and needs no SOC thresholds of its own.
"""

from __future__ import annotations

from hevval.sim._jit import kernel
from hevval.sim._records import params
from hevval.sim.hcu.interface import EmsOutput, EmsState
from hevval.sim.hcu.modes import EV, HEV
from hevval.sim.hcu.shift import shift_decision
from hevval.sim.hcu.wl_ecms import threshold_mode


@kernel
def rule_step(t_dem, mu, mu_min, mu_max, t_m_lo_b, t_m_hi_b, t_e_max):
    """(t_ev [N m], t_m,HEV [N m]): the EV threshold and the HEV motor torque for demand
    ``t_dem`` >= 0 [N m] on the input shaft; ``t_m_lo_b`` <= 0 <= ``t_m_hi_b`` the
    battery-limited motor limits, ``t_e_max`` the engine's full load."""
    x = min(max((mu - mu_min) / (mu_max - mu_min), 0.0), 1.0)
    t_e = min(t_dem + x * (-t_m_lo_b), t_e_max)
    return (1.0 - x) * t_m_hi_b, min(max(t_dem - t_e, t_m_lo_b), t_m_hi_b)


@kernel
def step(inp, st, P, maps):
    """One rule step behind the strategy interface: the mode by the threshold t_ev with
    WL-ECMS's hysteresis and dwell, the gear by the regulated shift map, as WL-ECMS."""
    p = params(P)  # a call, not inlined: the record is opened here (only the fields read are loaded)
    t_ev, t_mh = rule_step(inp.t_dem, inp.mu, p.hcu.mu_min, p.hcu.mu_max, inp.t_m_lo, inp.t_m_hi, inp.t_e_max)
    mode, mode_t = threshold_mode(st.mode, st.mode_t, inp, t_ev, P)
    t_e = 0.0
    t_m = 0.0
    if mode == HEV:
        t_m = t_mh
        t_e = min(max(inp.t_dem - t_m, 0.0), inp.t_e_max)
        t_m = min(max(inp.t_dem - t_e, inp.t_m_lo), inp.t_m_hi)
    elif mode == EV:
        t_m = min(max(inp.t_dem, inp.t_m_lo), inp.t_m_hi)
    gear = inp.gear
    if gear >= 1:
        gear = shift_decision(gear, inp.w_in, inp.accel, maps.sh_p, maps.sh_up, maps.sh_dn, maps.ratios,
                              p.engine.w_emax)
    return EmsOutput(mode, t_e, t_m, gear), EmsState(mode, mode_t, st.mem0, st.mem1)
