"""Willans-line fits and the explicit WL-ECMS tables (30)."""

import numpy as np
import pytest

from hevval.models import default_vehicle_dir, engine, load_vehicle
from hevval.sim.hcu.ecms import build_tables, load_tables, willans_fits

VEH = load_vehicle(default_vehicle_dir())


def test_willans_lines_fit_the_maps():
    wl = willans_fits(VEH)
    e = VEH.engine
    for j, w in enumerate(wl.w):
        t_max = float(e.full_load(w))
        if t_max <= 0:  # the cut-off speed: no torque to fit
            continue
        tq = np.linspace(0.1, 1.0, 10) * t_max
        pf = engine.fuel_power(engine.fuel_rate(tq, w, e), e)
        fit = (w * tq + wl.p0_e[j]) / wl.e_e[j]
        # a straight line through a convex map: within 10 % of the full-load fuel power (8 % at 800 rpm)
        assert np.max(np.abs(fit - pf)) / pf.max() < 0.10
        assert 0.25 < wl.e_e[j] < 0.5
        assert 0.6 < wl.e_m[j] <= 1.0 and 0.6 < wl.e_g[j] <= 1.0


def test_tables_follow_the_corner_rule():
    tab = build_tables(VEH)
    wl = tab.willans
    for j, w in enumerate(tab.w):
        t_hi, t_lo = float(VEH.motor.max_torque(w)), float(VEH.motor.min_torque(w))
        for i, mu in enumerate(tab.mu):
            tm = tab.t_m_hev[i, j]
            if mu < wl.e_m[j] / wl.e_e[j]:
                assert tm == pytest.approx(t_hi)
            elif mu > 1 / (wl.e_e[j] * wl.e_g[j]):
                assert tm == pytest.approx(t_lo)
            else:
                assert tm == 0.0
            assert 0.0 <= tab.t_dem_ev[i, j] <= t_hi + 1e-9
        # EV is given up earlier when electric energy is dearer
        assert np.all(np.diff(tab.t_dem_ev[:, j]) <= 1e-9)


def test_ev_threshold_is_where_the_hamiltonians_cross():
    """Direct check against the Willans Hamiltonians at one interior point."""
    tab = build_tables(VEH)
    wl = tab.willans
    e = VEH.engine
    p_idle = float(engine.fuel_power(engine.fuel_rate(0.0, e.idle_speed, e), e))
    for j in range(tab.w.size):
        for i in range(tab.mu.size):
            t = tab.t_dem_ev[i, j]
            if 1.0 < t < float(VEH.motor.max_torque(tab.w[j])) - 1.0 and tab.t_m_hev[i, j] == 0.0:
                w, mu = tab.w[j], tab.mu[i]
                h_ev = mu * (w * t / wl.e_m[j] + wl.p0_m[j]) + p_idle
                h_hev = (w * t + wl.p0_e[j]) / wl.e_e[j] + mu * wl.p0_m[j]
                assert h_ev == pytest.approx(h_hev, rel=1e-9)
                return
    pytest.fail("no interior threshold found")


def test_stored_tables_are_current():
    stored, fresh = load_tables(VEH), build_tables(VEH)
    np.testing.assert_allclose(stored.t_dem_ev, fresh.t_dem_ev, rtol=1e-5, atol=1e-3)
    np.testing.assert_allclose(stored.t_m_hev, fresh.t_m_hev, rtol=1e-5, atol=1e-3)
    np.testing.assert_allclose(stored.w, fresh.w, rtol=1e-5)
