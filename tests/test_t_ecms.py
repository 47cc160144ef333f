"""T-ECMS (29) and the rule baseline at single control steps against independent numpy
computations on the maps (hevval.models: fuel map (3), motor power map (6)-(7), battery
(8)-(10)), with the battery's power limits found by a dense search instead of the
compiled piecewise-linear walk."""

from __future__ import annotations

import numpy as np
import pytest

from hevval.models import battery as bat
from hevval.models import engine as eng
from hevval.models import motor as mot
from hevval.models.params import default_vehicle_dir, load_vehicle
from hevval.sim.hcu.rule import rule_step
from hevval.sim.hcu.t_ecms import t_ecms_step

VEH = load_vehicle(default_vehicle_dir())
E, M, B, A = VEH.engine, VEH.motor, VEH.battery, VEH.amt
I0 = VEH.body.final_drive_ratio
STEP = 10.0


def _battery(soc):
    voc = float(np.interp(soc, B.soc, B.ocv))
    rd = float(np.interp(soc, B.soc, B.r_discharge))
    rc = float(np.interp(soc, B.soc, B.r_charge))
    p_dis = min(B.voltage_min * (voc - B.voltage_min) / rd, 0.95 * voc ** 2 / (4 * rd))
    p_chg = B.voltage_max * (B.voltage_max - voc) / rc
    return voc, rd, rc, max(p_dis, 0.0), max(p_chg, 0.0)


def _kernel(t_dem, g_ref, w_out, mu, soc, p_aux=0.0, hyst=0.0, step=STEP):
    voc, rd, rc, pd, pc = _battery(soc)
    return t_ecms_step(t_dem, g_ref, w_out, mu, voc, rd, rc, B.coulombic_efficiency, pd, pc, p_aux,
                       E.idle_speed, E.max_speed, E.fuel_lhv, step, hyst,
                       E.full_load.x, E.full_load.y, E.fuel_map.x, E.fuel_map.y, E.fuel_map.z,
                       M.max_torque.x, M.max_torque.y, M.min_torque.y, M.power_map.x, M.power_map.y,
                       M.power_map.z, A.ratios, A.efficiencies, False)


def _h_numpy(g, tm, hev, t_dem, g_ref, w_out, mu, soc, p_aux=0.0):
    """Hamiltonian of (29) for the control (g, tm, hev), priced with the numpy models."""
    w = A.ratios[g - 1] * w_out
    p_el = np.asarray(mot.electric_power(tm, w, M)) + p_aux
    i = bat.current_from_power(-p_el, soc, B)
    p_batt = -np.interp(soc, B.soc, B.ocv) * np.where(i > 0, B.coulombic_efficiency * i, i)
    if hev:
        td = t_dem * A.ratios[g_ref - 1] * A.efficiencies[g_ref - 1] / (A.ratios[g - 1] * A.efficiencies[g - 1])
        pf = eng.fuel_power(eng.fuel_rate(td - tm, max(w, E.idle_speed), E), E)
    else:
        pf = eng.fuel_power(eng.fuel_rate(0.0, E.idle_speed, E), E)
    return pf + mu * p_batt, p_el


def _dense(t_dem, g_ref, w_out, mu, soc, p_aux=0.0, res=0.25):
    """Minimum of (29) over every gear and T_m on a ``res`` N m grid (EV included)."""
    _, _, _, pd, pc = _battery(soc)
    best = (np.inf, None)
    for g in range(1, A.n_gears + 1):
        w = A.ratios[g - 1] * w_out
        if w > E.max_speed:
            continue
        td = t_dem * A.ratios[g_ref - 1] * A.efficiencies[g_ref - 1] / (A.ratios[g - 1] * A.efficiencies[g - 1])
        lo, hi = (float(x) for x in mot.torque_limits(w, M))
        tm = np.arange(np.ceil(lo / res) * res, hi + 1e-9, res)
        for hev in (False, True):
            if hev:
                if not (w >= E.idle_speed or g == 1):
                    continue
                te_max = float(E.full_load(max(w, E.idle_speed)))
                cand = tm[(td - tm >= 0) & (td - tm <= te_max)]
            else:
                cand = np.array([td]) if lo <= td <= hi else np.array([])
            if cand.size == 0:
                continue
            h, p_el = _h_numpy(g, cand, hev, t_dem, g_ref, w_out, mu, soc, p_aux)
            h = np.where((p_el <= pd) & (-p_el <= pc), h, np.inf)
            k = int(np.argmin(h))
            if h[k] < best[0]:
                best = (float(h[k]), (g, float(cand[k]), hev))
    return best


CASES = [  # t_dem [N m] in g_ref, g_ref, vehicle speed [km/h], mu, soc
    (300.0, 2, 20.0, 2.6, 0.6), (800.0, 3, 35.0, 2.6, 0.6), (150.0, 4, 50.0, 2.0, 0.5),
    (600.0, 5, 60.0, 3.2, 0.7), (800.0, 1, 8.0, 2.6, 0.6), (100.0, 3, 30.0, 4.0, 0.35),
    (450.0, 6, 80.0, 2.4, 0.75), (50.0, 2, 15.0, 2.6, 0.31),
]


@pytest.mark.parametrize("t_dem,g_ref,kmh,mu,soc", CASES)
def test_choice_against_dense_search(t_dem, g_ref, kmh, mu, soc):
    w_out = kmh / 3.6 * I0 / VEH.body.wheel_radius
    g, hev, tm, h = _kernel(t_dem, g_ref, w_out, mu, soc)
    # the kernel's own price of its choice is the numpy models' price
    h_np, _ = _h_numpy(g, tm, hev, t_dem, g_ref, w_out, mu, soc)
    assert h == pytest.approx(float(h_np), rel=1e-9, abs=1e-6)
    # no 0.25 N m grid point does better than the 10 N m search by more than the grid can explain:
    # |dH/dT_m| <= (P_fuel slope + mu P_el slope) w <= ~3 w per N m, times 5 N m
    h_dense, choice = _dense(t_dem, g_ref, w_out, mu, soc)
    w_g = A.ratios[choice[0] - 1] * w_out
    assert h <= h_dense + 5.0 * STEP * 0.5 * 3.0 * max(w_g, E.idle_speed) * mu
    assert h >= h_dense - 0.25 * 3.0 * max(w_g, E.idle_speed) * mu  # the dense grid misses exact ends by < 0.25


def test_exact_on_its_own_grid():
    """With a 0.25 N m step the kernel searches the dense grid itself: same optimum."""
    for t_dem, g_ref, kmh, mu, soc in CASES:
        w_out = kmh / 3.6 * I0 / VEH.body.wheel_radius
        g, hev, tm, h = _kernel(t_dem, g_ref, w_out, mu, soc, step=0.25)
        h_dense, _ = _dense(t_dem, g_ref, w_out, mu, soc)
        assert h <= h_dense + 1e-6 * abs(h_dense)


def test_gear_hysteresis_keeps_the_gear():
    w_out = 50.0 / 3.6 * I0 / VEH.body.wheel_radius
    g0, _, _, h0 = _kernel(150.0, 4, w_out, 2.0, 0.5, hyst=0.0)
    g1, _, _, h1 = _kernel(150.0, 4, w_out, 2.0, 0.5, hyst=0.5)
    assert g0 == 5  # the case is one where another gear is cheaper
    assert g1 == 4 and h1 >= h0


def test_beyond_the_powertrain_falls_back_to_full_torque():
    """1200 N m at 8 km/h in first gear is more than engine (887) plus motor (276) give."""
    w_out = 8.0 / 3.6 * I0 / VEH.body.wheel_radius
    assert _dense(1200.0, 1, w_out, 2.6, 0.6)[1] is None
    g, hev, tm, _ = _kernel(1200.0, 1, w_out, 2.6, 0.6)
    assert (g, hev) == (1, True)
    assert tm == pytest.approx(float(M.max_torque(A.ratios[0] * w_out)))


def test_rule_step_by_hand():
    lo, hi, te_max = -900.0, 1000.0, 1100.0
    x = (2.6 - 1.0) / 4.0
    t_ev, t_mh = rule_step(700.0, 2.6, 1.0, 5.0, lo, hi, te_max)
    assert t_ev == pytest.approx((1 - x) * hi)
    assert t_mh == pytest.approx(700.0 - min(700.0 + x * 900.0, te_max))  # charging: engine above demand
    t_ev, t_mh = rule_step(1500.0, 5.0, 1.0, 5.0, lo, hi, te_max)  # engine at full load, motor assists
    assert t_ev == 0.0 and t_mh == pytest.approx(1500.0 - te_max)
    t_ev, _ = rule_step(100.0, 0.5, 1.0, 5.0, lo, hi, te_max)  # below the range: electric as far as it goes
    assert t_ev == hi


def test_regulated_variant_takes_the_shift_map_gear_and_searches_the_split_in_it():
    """``t-ecms-map``: gear from the regulated map (as WL-ECMS), split by the search in that gear."""
    from hevval.ems.timing import strategy_maps
    from hevval.sim.hcu import t_ecms
    from hevval.sim.hcu.interface import EmsInput, EmsState
    from hevval.sim.hcu.modes import HEV
    from hevval.sim.hcu.shift import shift_decision
    from hevval.sim.simulate import setup

    st = setup()
    maps = strategy_maps(st)
    kmh, g, t_dem, mu, soc = 50.0, 4, 600.0, 2.6, 0.6
    w_out = kmh / 3.6 * I0 / VEH.body.wheel_radius
    w_in = A.ratios[g - 1] * w_out
    voc, rd, rc, pd, pc = _battery(soc)
    lo, hi = (float(x) for x in mot.torque_limits(w_in, M))
    inp = EmsInput(t_dem, 0.6, kmh / 3.6, w_in, g, soc, mu, float(E.full_load(w_in)), lo, hi, pd, pc, voc, rd, rc, 0.01)
    out, _ = t_ecms._step.py_func(inp, EmsState(HEV, 5.0, 0.0, 0.0), st.P, maps, True)
    assert out.gear == shift_decision(g, w_in, 0.6, maps.sh_p, maps.sh_up, maps.sh_dn, maps.ratios, E.max_speed)
    only = t_ecms_step(t_dem, g, w_out, mu, voc, rd, rc, B.coulombic_efficiency, pd, pc, 0.0, E.idle_speed,
                       E.max_speed, E.fuel_lhv, STEP, 0.05, E.full_load.x, E.full_load.y, E.fuel_map.x,
                       E.fuel_map.y, E.fuel_map.z, M.max_torque.x, M.max_torque.y, M.min_torque.y,
                       M.power_map.x, M.power_map.y, M.power_map.z, A.ratios, A.efficiencies, True)
    assert only[0] == g and out.mode == HEV
    assert out.t_m == pytest.approx(min(max(only[2], lo), hi))
