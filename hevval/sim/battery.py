"""Battery component (paper eqs. (8)-(11)): the pack's power limits the HCU sees, and one step.

The scalar twins of :mod:`hevval.models.battery` (open-circuit voltage and the charge /
discharge resistance (8)-(9)) are in :mod:`hevval.sim.plant`; ``tests/test_sim_twins.py`` and
``tests/test_sim_directions.py`` hold them and the recorded voltage to the model.  Sign
convention: current and terminal power positive charging.
"""

from __future__ import annotations

import math

from hevval.sim._jit import component
from hevval.sim.plant import battery_ocv, battery_resistance


@component
def power_limits(soc, p, b_soc, b_ocv, b_rd, b_rc):
    """(V_oc [V], R_dis, R_chg [ohm], P_dis, P_chg [W]) at ``soc``: the discharge power that keeps
    the terminal voltage above V_min (and 95 % of the matched-load maximum V_oc^2 / 4R), the charge
    power that keeps it below V_max; zero beyond the SOC window."""
    voc = battery_ocv(soc, b_soc, b_ocv)
    r_d = battery_resistance(soc, -1.0, b_soc, b_rd, b_rc)
    r_c = battery_resistance(soc, 1.0, b_soc, b_rd, b_rc)
    p_dis, p_chg = limits(voc, r_d, r_c, soc, p)
    return voc, r_d, r_c, p_dis, p_chg


@component
def limits(e, r_d, r_c, soc, p):
    """(P_dis, P_chg) [W] of a source voltage ``e`` [V] behind the resistances ``r_d``, ``r_c`` [ohm]
    (V_oc and R of eq. (8) here; the polarised source voltage and R_0 in :mod:`hevval.sim.battery_rc`)."""
    p_dis = min(p.battery.v_min * (e - p.battery.v_min) / r_d, 0.95 * e * e / (4.0 * r_d))
    p_chg = p.battery.v_max * (p.battery.v_max - e) / r_c
    if soc <= p.battery.soc_min:
        p_dis = 0.0
    if soc >= p.battery.soc_max:
        p_chg = 0.0
    return p_dis, p_chg


@component
def step(p_term, voc, r_d, r_c, soc, p):
    """One step at terminal power ``p_term`` [W, + charging] with this step's V_oc and R:
    (I [A], U [V], R used [ohm], I_eff [A] after the coulombic efficiency (11), SOC after the step).
    Current from (10), I = (-V_oc + sqrt(V_oc^2 + 4 R P)) / 2R (a discharge beyond V_oc^2 / 4R
    is clipped), the same arithmetic as :func:`hevval.sim.plant.battery_current`."""
    r_b = r_c if p_term > 0.0 else r_d
    i_b = (-voc + math.sqrt(max(voc * voc + 4.0 * r_b * p_term, 0.0))) / (2.0 * r_b)
    u_b = voc + r_b * i_b
    i_eff = p.battery.eta_c * i_b if i_b > 0.0 else i_b
    soc += i_eff * p.run.dt / p.battery.capacity
    return i_b, u_b, r_b, i_eff, soc
