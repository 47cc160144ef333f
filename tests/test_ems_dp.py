"""DP of issue 13 against brute force over every control sequence of a tiny cycle, with
the battery stepped by the numpy model (hevval.models.battery, eqs. (8)-(11)) instead of
the DP's compiled step; and the backward model's demand against a hand computation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

from hevval.ems.backward import control_table
from hevval.ems.dp import solve
from hevval.models import battery as bat
from hevval.models.params import default_vehicle_dir, load_vehicle
from hevval.sim.cycles import Cycle

VEH = load_vehicle(default_vehicle_dir())
TINY = Cycle("tiny", np.arange(7.0), np.array([0.0, 1.0, 2.2, 3.2, 3.6, 3.6, 2.5]))
SOC0, TOL = 0.6, 5e-4


def _limits(soc):
    b = VEH.battery
    voc = np.interp(soc, b.soc, b.ocv)
    rd = np.interp(soc, b.soc, b.r_discharge)
    rc = np.interp(soc, b.soc, b.r_charge)
    p_dis = np.minimum(b.voltage_min * (voc - b.voltage_min) / rd, 0.95 * voc ** 2 / (4 * rd))
    return p_dis, b.voltage_max * (b.voltage_max - voc) / rc


def _battery_step(soc, p_el, dt):
    """SOC after drawing p_el [W] for dt [s], nan where the pack's limits refuse it."""
    b = VEH.battery
    p_dis, p_chg = _limits(soc)
    i = bat.current_from_power(-p_el, soc, b)
    i_eff = np.where(i > 0, b.coulombic_efficiency * i, i)
    nxt = soc + i_eff * dt / b.capacity
    return np.where((p_el <= p_dis) & (-p_el <= p_chg), nxt, np.nan)


def _brute_force(table):
    """Minimum fuel over every sequence of admissible controls ending in the final band."""
    soc = np.array([SOC0])
    fuel = np.array([0.0])
    seqs = np.zeros((1, 0), np.int64)
    for k in range(table.n_steps):
        cs = np.flatnonzero(np.isfinite(table.fuel[k]))
        nxt = _battery_step(soc[:, None], table.p_el[k, cs][None, :], table.dt)
        f = fuel[:, None] + table.fuel[k, cs][None, :]
        keep = np.isfinite(nxt)
        rows, cols = np.nonzero(keep)
        soc, fuel = nxt[rows, cols], f[rows, cols]
        seqs = np.hstack([seqs[rows], cs[cols][:, None]])
    ok = np.abs(soc - SOC0) <= TOL + 1e-12
    assert ok.sum() > 100, "the tiny problem must have many feasible sequences"
    best = np.argmin(np.where(ok, fuel, np.inf))
    return fuel[best], seqs[best], ok.size


def _replay(table, ctrl):
    soc = SOC0
    for k, c in enumerate(ctrl):
        soc = float(_battery_step(np.array(soc), np.array(table.p_el[k, c]), table.dt))
    return soc


@pytest.fixture(scope="module")
def tiny_table():
    return control_table(TINY, VEH, n_splits=7, gears=[1, 2])


def test_dp_matches_brute_force(tiny_table):
    opt, seq, n_seq = _brute_force(tiny_table)
    assert n_seq > 100_000
    res = solve(tiny_table, VEH, soc0=SOC0, soc_points=2001, final_tol=TOL)
    # the DP's SOC trajectory is the numpy battery's on the same controls
    soc_end = _replay(tiny_table, res.control)
    assert soc_end == pytest.approx(res.soc[-1], abs=1e-10)
    assert abs(soc_end - SOC0) <= TOL + 1e-9
    # it is one of the enumerated sequences, so never below the optimum, and on a fine grid at it
    assert res.fuel_kg >= opt - 1e-12
    assert res.fuel_kg <= opt * (1 + 2e-3)


@pytest.mark.parametrize("points,bound", [(21, 0.15), (301, 0.01)])
def test_boundary_line_on_a_coarse_grid(tiny_table, points, bound):
    """21 SOC points (0.025 apart) and 301 (0.0017) against a final band 0.001 wide: only the
    boundary-line interpolation keeps the cost-to-go finite near the band (without it the DP
    finds no admissible control).  The coarse grid's cost is bounded by its interpolation
    between the two lines over the whole 0.01 SOC swing of the cycle (measured +9.6 %)."""
    opt, _, _ = _brute_force(tiny_table)
    res = solve(tiny_table, VEH, soc0=SOC0, soc_points=points, final_tol=TOL)
    assert abs(_replay(tiny_table, res.control) - SOC0) <= TOL + 1e-9
    assert opt - 1e-12 <= res.fuel_kg <= opt * (1 + bound)


def test_backward_demand_by_hand():
    """Input-shaft torque and fuel of one engine-only control against the formulas of the
    module docstring, with scipy's interpolator on the fuel map."""
    tab = control_table(TINY, VEH, n_splits=5)
    b, am, e = VEH.body, VEH.amt, VEH.engine
    k, g = 3, 2  # 3.2 -> 3.6 m/s in second gear
    v, a = 3.4, 0.4
    m_eff = b.mass + b.wheel_inertia / b.wheel_radius ** 2
    f_w = m_eff * a + b.road_load_a + b.road_load_c * v * v
    kk = am.ratios[g - 1] * b.final_drive_ratio / b.wheel_radius
    t_req = f_w / (kk * am.efficiencies[g - 1] * b.final_drive_efficiency) + (am.input_inertia + VEH.motor.inertia) * kk * a
    w = kk * v
    assert w > e.idle_speed
    t_e = t_req + e.inertia * kk * a
    c = (g - 1) * 6 + 1 + 2  # split slot f = 0 (engine only)
    assert tab.t_m[k, c] == 0.0
    assert tab.t_e[k, c] == pytest.approx(t_e, rel=1e-12)
    fm = RegularGridInterpolator((e.fuel_map.x, e.fuel_map.y), e.fuel_map.z)
    assert tab.fuel[k, c] == pytest.approx(float(fm([[w, t_e]])[0]) * 1.0, rel=1e-9)
    # EV of the same step: motor gives all, engine idles
    assert tab.t_m[k, c - 3] == pytest.approx(t_req, rel=1e-12)


def test_demand_beyond_the_powertrain_is_capped():
    """3 m/s^2 at 40 km/h is beyond engine + motor in every gear: the step is capped at the
    strongest gear's full torque (engine at full load, motor at its limit), and the DP still solves."""
    cyc = Cycle("steep", np.arange(5.0), np.array([10.0, 13.0, 13.0, 12.0, 10.0]))
    tab = control_table(cyc, VEH, n_splits=5)
    assert tab.capped_steps == 1
    feas = np.flatnonzero(np.isfinite(tab.fuel[0]))
    assert feas.size >= 1
    c = feas[0]
    w_e = tab.w_e[0, c]
    assert tab.t_e[0, c] == pytest.approx(float(VEH.engine.full_load(w_e)), rel=1e-6)
    assert tab.t_m[0, c] == pytest.approx(float(VEH.motor.max_torque(tab.w_in[0, c])), rel=1e-9)
    res = solve(tab, VEH, soc0=SOC0, soc_points=301, final_tol=2e-3)
    assert abs(res.soc[-1] - SOC0) <= 2e-3 + 1e-9


def test_t_ecms_on_the_backward_model_is_near_the_dp():
    """On one model, ECMS with a constant mu* is within about 1 % of DP (the literature the paper
    cites); here within 1 % with both ending inside the DP's final band."""
    from hevval.ems.backward_ecms import t_ecms_backward
    from hevval.sim.cycles import load_cycle

    tab = control_table(load_cycle("ece15"), VEH)
    dp = solve(tab, VEH, soc0=SOC0, soc_points=301, final_tol=TOL)
    fuel, soc_end, mu = t_ecms_backward(tab, VEH, soc0=SOC0, tol=TOL)
    assert abs(soc_end - SOC0) <= TOL and 1.0 < mu < 5.0
    # the SOC difference valued at mu* keeps the comparison charge-sustaining
    b = VEH.battery
    d_kg = mu * (soc_end - dp.soc[-1]) * b.capacity * float(np.interp(SOC0, b.soc, b.ocv)) / VEH.engine.fuel_lhv
    assert dp.fuel_kg - 2e-3 * dp.fuel_kg <= fuel - d_kg <= dp.fuel_kg * 1.01
