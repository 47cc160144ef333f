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


@kernel
def rule_step(t_dem, mu, mu_min, mu_max, t_m_lo_b, t_m_hi_b, t_e_max):
    """(hev, t_m [N m], t_ev [N m]) for demand ``t_dem`` >= 0 [N m] on the input shaft;
    ``t_m_lo_b`` <= 0 <= ``t_m_hi_b`` the battery-limited motor limits, ``t_e_max`` the engine's."""
    x = min(max((mu - mu_min) / (mu_max - mu_min), 0.0), 1.0)
    t_ev = (1.0 - x) * t_m_hi_b
    if t_dem < t_ev:
        return False, t_dem, t_ev
    t_e = min(t_dem + x * (-t_m_lo_b), t_e_max)
    t_m = min(max(t_dem - t_e, t_m_lo_b), t_m_hi_b)
    return True, t_m, t_ev
