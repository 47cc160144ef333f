"""The pluggable energy-management interface (hevval/sim/hcu/strategy.py) and WL-ECMS behind it."""

import shutil

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

from hevval.core.errors import HevvalInputError
from hevval.models import default_vehicle_dir, load_vehicle
from hevval.sim import layout as L
from hevval.sim.hcu import wl_ecms
from hevval.sim.hcu.ecms import load_tables
from hevval.sim.hcu.interface import EmsInput, EmsState, StrategyMaps
from hevval.sim.hcu.modes import EV, HEV, REGEN
from hevval.sim.hcu.strategy import STRATEGIES, ems_step, strategy_id
from hevval.sim.simulate import setup, simulate

VEH = load_vehicle(default_vehicle_dir())


def _maps(st):
    return StrategyMaps(**{name: st.table(name) for name in StrategyMaps._fields})


def _inp(**kw):
    base = dict(t_dem=600.0, accel=0.5, v=10.0, w_in=150.0, gear=3, soc=0.6, mu=2.6, t_e_max=900.0,
                t_m_lo=-800.0, t_m_hi=800.0, p_dis=1e5, p_chg=1e5, voc=600.0, r_dis=0.1, r_chg=0.1, dt=0.01)
    base.update(kw)
    return EmsInput(**base)


def test_maps_are_the_tables_by_name():
    st = setup()
    m = _maps(st)
    tab = load_tables(VEH)
    assert np.array_equal(m.e_tdem, tab.t_dem_ev) and np.array_equal(m.e_tmh, tab.t_m_hev)
    assert np.array_equal(m.ratios, VEH.amt.ratios) and np.array_equal(m.fm_z, VEH.engine.fuel_map.z)


@pytest.mark.parametrize("mu,w", [(2.0, 120.0), (2.6, 150.0), (3.3, 180.0), (4.5, 210.0)])
def test_hev_split_is_the_table_value(mu, w):
    """In HEV the motor target is T*_m,HEV(mu, w) of (30) (scipy's bilinear interpolation of the
    table), the engine the rest of the demand."""
    st = setup()
    P = st.P
    tab = load_tables(VEH)
    t_mh = float(RegularGridInterpolator((tab.mu, tab.w), tab.t_m_hev)((mu, w)))
    t_star = float(RegularGridInterpolator((tab.mu, tab.w), tab.t_dem_ev)((mu, w)))
    t_dem = max(t_star * 1.5 + 50.0, t_mh + 50.0)
    inp = _inp(t_dem=t_dem, mu=mu, w_in=w, t_e_max=5000.0, t_m_hi=5000.0)
    out, new = wl_ecms.step.py_func(inp, EmsState(HEV, 5.0, 0.0, 0.0), P, _maps(st))
    assert out.mode == HEV and new.mode == HEV
    assert out.t_m == pytest.approx(t_mh, abs=1e-9)
    assert out.t_e == pytest.approx(t_dem - t_mh, abs=1e-9)


def test_mode_hysteresis_dwell_and_regen():
    st = setup()
    P, maps = st.P, _maps(st)
    big = _inp(t_dem=1e4, t_m_hi=2e4)  # far above the EV threshold, the motor could still carry it
    out, s = wl_ecms.step.py_func(big, EmsState(EV, 0.0, 0.0, 0.0), P, maps)
    assert out.mode == EV  # the dwell holds EV for mode_dwell_s
    out, s = wl_ecms.step.py_func(big, EmsState(EV, P[L.P_MODE_DWELL], 0.0, 0.0), P, maps)
    assert out.mode == HEV and s.mode_t == 0.0
    out, s = wl_ecms.step.py_func(_inp(accel=0.0, v=5.0), EmsState(HEV, 9.0, 0.0, 0.0), P, maps)
    assert out.mode == REGEN and out.t_m == 0.0 and out.t_e == 0.0
    out, s = wl_ecms.step.py_func(_inp(accel=0.0, v=0.0), EmsState(HEV, 9.0, 0.0, 0.0), P, maps)
    assert out.mode == EV


def test_gear_request_is_the_shift_map():
    st = setup()
    P, maps = st.P, _maps(st)
    w_up, w_dn = np.interp(1.0, maps.sh_p, maps.sh_up), np.interp(1.0, maps.sh_p, maps.sh_dn)
    r = maps.ratios
    # above the upshift line and landing above the downshift line with its 10 % margin
    w = 1.02 * max(w_up, 1.1 * w_dn * r[1] / r[2])
    out, _ = wl_ecms.step.py_func(_inp(accel=1.0, w_in=w, gear=2), EmsState(HEV, 5.0, 0, 0), P, maps)
    assert out.gear == 3
    out, _ = wl_ecms.step.py_func(_inp(accel=1.0, w_in=0.5 * (w_up + w_dn), gear=2), EmsState(HEV, 5.0, 0, 0), P, maps)
    assert out.gear == 2
    # below the downshift line, and the lower gear lands below the upshift line with its margin
    assert 0.95 * w_dn * r[2] / r[3] < 0.9 * w_up
    out, _ = wl_ecms.step.py_func(_inp(accel=1.0, w_in=0.95 * w_dn, gear=4), EmsState(HEV, 5.0, 0, 0), P, maps)
    assert out.gear == 3
    out, _ = wl_ecms.step.py_func(_inp(gear=0), EmsState(HEV, 5.0, 0, 0), P, maps)
    assert out.gear == 0  # in neutral the strategy asks for nothing


def test_every_registered_strategy_dispatches():
    st = setup()
    for name, sid in STRATEGIES.items():
        out, s = ems_step.py_func(sid, _inp(), EmsState(EV, 0.0, 0.0, 0.0), st.P, _maps(st))
        assert out.mode in (EV, HEV, REGEN) and np.isfinite(out.t_e + out.t_m)


def test_strategy_selection_by_argument_and_vehicle(tmp_path):
    a = simulate("ece15", mu=2.6)
    b = simulate("ece15", mu=2.6, strategy="WL-ECMS")
    assert np.array_equal(a.stats, b.stats)
    assert b.run.meta.extra["strategy"] == "wl-ecms"
    with pytest.raises(HevvalInputError, match="unknown energy-management strategy 'nope'"):
        simulate("ece15", strategy="nope")
    d = tmp_path / "bus"
    shutil.copytree(default_vehicle_dir(), d)
    toml = d / "vehicle.toml"
    toml.write_text(toml.read_text().replace('strategy = "wl-ecms"', 'strategy = "t-ecms-typo"'))
    with pytest.raises(HevvalInputError) as e:
        setup(str(d))
    assert "vehicle.toml" in str(e.value) and "t-ecms-typo" in str(e.value)
    assert strategy_id("wl-ecms") == setup().P[L.P_EMS_STRATEGY]
