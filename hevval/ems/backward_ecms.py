"""T-ECMS (29) on the DP's backward model: the same controls, the same battery step, a constant
mu* found by the middle-point method so that the final SOC lands in the DP's final band.

This is how the literature the paper cites (Musardo et al. 2005, Kim et al. 2011) compares
ECMS with DP -- both on one model -- and so separates what the strategy loses from what
the closed loop (shifts, engagements, driver, anti-jerk) adds on top of the backward
model (:mod:`hevval.ems.backward` lists what that model leaves out).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hevval.ems.backward import ControlTable
from hevval.ems.dp import _battery, _dsoc
from hevval.models.params import Vehicle


@njit(cache=True)
def _run(mu, lhv, dt, soc0, soc_lo, soc_hi, fuel, p_el, b_soc, b_ocv, b_rd, b_rc, v_min, v_max, eta_c, dt_q,
         ctrl):
    """Greedy minimisation of fuel power + mu x SOC-moving battery power at every step, within the
    battery's power limits and the SOC window as the DP; final SOC.  Where no control is admissible
    (a capped step at a low SOC), the one drawing least from the battery is taken."""
    n, nc = fuel.shape
    x = soc0
    for k in range(n):
        voc, rd, rc, pd, pc = _battery(x, b_soc, b_ocv, b_rd, b_rc, v_min, v_max)
        best, best_c, best_d = np.inf, -1, 0.0
        least, least_c = np.inf, -1
        for c in range(nc):
            if not np.isfinite(fuel[k, c]):
                continue
            if p_el[k, c] < least:
                least, least_c = p_el[k, c], c
            d = _dsoc(p_el[k, c], voc, rd, rc, pd, pc, eta_c, dt_q)
            if np.isnan(d) or x + d < soc_lo or x + d > soc_hi:
                continue
            # P_batt = -V_oc eta_c(I) I = -V_oc Q dSOC / dt
            h = fuel[k, c] * lhv / dt - mu * voc * d / dt_q
            if h < best:
                best, best_c, best_d = h, c, d
        if best_c < 0:
            best_c = least_c
            best_d = _dsoc(p_el[k, best_c], voc, rd, rc, np.inf, np.inf, eta_c, dt_q)
        ctrl[k] = best_c
        x += best_d
    return x


def t_ecms_backward(table: ControlTable, veh: Vehicle, soc0: float = 0.6, tol: float = 5e-4,
                    lo: float = 1.0, hi: float = 5.0, max_iter: int = 40):
    """(fuel [kg], final SOC, mu*) of T-ECMS on ``table`` with mu* bisected into SOC_0 +- ``tol``
    (the closest run if the bracket collapses first)."""
    b = veh.battery
    bat = (np.ascontiguousarray(b.soc, float), np.ascontiguousarray(b.ocv, float),
           np.ascontiguousarray(b.r_discharge, float), np.ascontiguousarray(b.r_charge, float),
           float(b.voltage_min), float(b.voltage_max), float(b.coulombic_efficiency), table.dt / b.capacity)
    ctrl = np.zeros(table.n_steps, np.int64)
    fuel, p_el = np.ascontiguousarray(table.fuel), np.ascontiguousarray(table.p_el)
    best = None

    def final(mu):
        nonlocal best
        x = _run(mu, veh.engine.fuel_lhv, table.dt, soc0, b.soc_min, b.soc_max, fuel, p_el, *bat, ctrl)
        f = float(np.sum(fuel[np.arange(table.n_steps), ctrl]))
        if best is None or abs(x - soc0) < abs(best[1] - soc0):
            best = (f, x, mu)
        return x - soc0

    if final(lo) > 0 or final(hi) < 0:
        return best
    for _ in range(max_iter):
        if abs(best[1] - soc0) <= tol:
            break
        mid = 0.5 * (lo + hi)
        if final(mid) > 0:
            hi = mid
        else:
            lo = mid
    return best
