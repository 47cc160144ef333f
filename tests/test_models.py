"""Subsystem models against closed-form solutions and independent references."""

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hs

from hevval.models import amt, battery, clutch, engine, motor
from hevval.models import vehicle as veh
from hevval.models.dynamics import first_order_lag
from hevval.models.params import RPM

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


# -- battery -------------------------------------------------------------------------
@settings(max_examples=100, deadline=None)
@given(hs.floats(-60e3, 40e3), hs.floats(0.05, 0.95))
def test_current_from_power_delivers_the_power(vehicle_power, soc):
    from hevval.models.params import default_vehicle_dir, load_vehicle

    p = load_vehicle(default_vehicle_dir()).battery
    i = battery.current_from_power(vehicle_power, soc, p)
    v = battery.terminal_voltage(i, soc, p)
    p_max_dis = battery.open_circuit_voltage(soc, p) ** 2 / (4 * battery.internal_resistance(soc, -1, p))
    if vehicle_power > -p_max_dis:
        assert float(v * i) == pytest.approx(vehicle_power, rel=1e-9, abs=1e-6)
        if abs(vehicle_power) > 1e-6:
            assert np.sign(i) == np.sign(vehicle_power)


def test_resistance_switches_with_current_sign(vehicle):
    p = vehicle.battery
    assert battery.internal_resistance(0.6, 10.0, p) == pytest.approx(np.interp(0.6, p.soc, p.r_charge))
    assert battery.internal_resistance(0.6, -10.0, p) == pytest.approx(np.interp(0.6, p.soc, p.r_discharge))
    # 336.3 V at 60 % SOC (the pack table), lower under discharge, higher under charge
    assert battery.open_circuit_voltage(0.6, p) == pytest.approx(336.288)
    assert battery.terminal_voltage(-100, 0.6, p) == pytest.approx(336.288 - 100 * 0.30036)
    assert battery.terminal_voltage(100, 0.6, p) == pytest.approx(336.288 + 100 * 0.27538)


def test_soc_by_coulomb_counting(vehicle):
    p = vehicle.battery
    t = np.linspace(0, 600, 6001)
    # 11 A discharge for 600 s removes 11*600/(11*3600) = 1/6 of the capacity
    soc = battery.soc_from_current(t, np.full(t.size, -11.0), 0.7, p)
    assert soc[-1] == pytest.approx(0.7 - 1 / 6, rel=1e-12)
    # charging counts with the coulombic efficiency
    soc = battery.soc_from_current(t, np.full(t.size, 11.0), 0.3, p)
    assert soc[-1] == pytest.approx(0.3 + p.coulombic_efficiency / 6, rel=1e-12)
    # sine current: trapezoid integral matches the closed form
    i = 20 * np.sin(2 * np.pi * t / 600)
    soc = battery.soc_from_current(t, i, 0.5, p)
    eta = p.coulombic_efficiency
    # integral over the charging half-period [0, 300] of 20 sin = 20*600/pi
    assert soc[3000] == pytest.approx(0.5 + eta * 20 * 600 / np.pi / p.capacity, rel=1e-5)


# -- engine --------------------------------------------------------------------------
def test_engine_throttle_map_ends(vehicle):
    e = vehicle.engine
    w = np.array([600, 1400, 2200]) * RPM
    np.testing.assert_allclose(engine.torque(1.0, w, e), [450.45, 900.9, 716.2])
    np.testing.assert_allclose(engine.torque(0.0, w, e), [-32.98, -64.08, -93.29])
    tq = engine.torque(0.37, w, e)
    np.testing.assert_allclose(engine.throttle_for_torque(tq, w, e), 0.37)


def test_fuel_map_against_source_points(vehicle):
    """On the measured speed lines the grid reproduces the VECTO points (torque-scaled)."""
    src = pd.read_csv(ROOT / "tests" / "data" / "maps" / "engine_165kW_scaled_from_vecto175kW_fuel_map.csv")
    src = src[(src.torque_Nm >= 0) & (src.engine_speed_rpm < 2600)]
    f = engine.fuel_rate(src.torque_Nm.to_numpy(), src.engine_speed_rpm.to_numpy() * RPM, vehicle.engine)
    # the 10 N m grid step costs at most ~1.5 % where the low-load curve bends
    np.testing.assert_allclose(f, src.fuel_rate_g_per_s.to_numpy() * 1e-3, rtol=0.015, atol=1e-8)
    assert np.median(np.abs(f / (src.fuel_rate_g_per_s.to_numpy() * 1e-3) - 1)) < 0.003
    # fuel cut while motoring; best BSFC about 191 g/kWh at 1400 rpm, 900 N m
    assert engine.fuel_rate(-50.0, 1200 * RPM, vehicle.engine) == 0
    bsfc = engine.fuel_rate(900.0, 1400 * RPM, vehicle.engine) * 3.6e9 / (900 * 1400 * RPM)
    assert bsfc == pytest.approx(191, abs=2)


# -- motor ---------------------------------------------------------------------------
def test_motor_envelope_and_power(vehicle):
    m = vehicle.motor
    w = 1000 * RPM
    lo, hi = motor.torque_limits(w, m)
    assert hi == pytest.approx(401 * 40 / 58.119, rel=1e-3) and lo == pytest.approx(-hi)
    assert float(hi * w) <= 40e3 * 1.001
    assert motor.limit_torque(1e4, w, m) == pytest.approx(hi)
    # motoring draws more than the shaft power, generating returns less
    assert motor.electric_power(100.0, w, m) > 100 * w
    assert 0 > motor.electric_power(-100.0, w, m) > -100 * w
    eta = motor.efficiency(np.array([100.0, -100.0]), w, m)
    assert np.all((eta > 0.7) & (eta < 1.0))


# -- first-order lag (clutch actuator, motor torque) --------------------------------
def test_first_order_lag_step_response():
    dt, tau = 0.01, 0.05
    y = first_order_lag(np.ones(101), dt, tau)
    t = np.arange(101) * dt
    np.testing.assert_allclose(y, 1 - np.exp(-t / tau), rtol=1e-12, atol=1e-15)


# -- clutch --------------------------------------------------------------------------
def test_clutch_states(vehicle):
    c = vehicle.clutch
    cap = float(clutch.torque_capacity(0.5, c))
    tq, st = clutch.transmitted_torque(np.array([0.5 * cap, 1.1 * cap, 1.5 * cap, -1.5 * cap]), 0.5, c)
    np.testing.assert_allclose(tq, [0.5 * cap, 1.1 * cap, cap, -cap])  # sticks up to gamma = 1.2
    np.testing.assert_array_equal(st, [clutch.LOCK, clutch.LOCK, clutch.SLIP, clutch.SLIP])
    tq, st = clutch.transmitted_torque(300.0, 0.0, c)
    assert tq == 0 and st == clutch.OPEN


# -- AMT -----------------------------------------------------------------------------
def test_amt_torque_and_speed(vehicle):
    a = vehicle.amt
    np.testing.assert_allclose(amt.output_torque([100, 100, -100, 100], [1, 6, 1, 0], a),
                               [100 * 6.7 * 0.96, 100 * 0.73 * 0.975, -100 * 6.7 / 0.96, 0])
    assert amt.input_speed(10.0, 2, a) == pytest.approx(38.0)
    assert np.isnan(amt.input_speed(10.0, 0, a))


# -- vehicle -------------------------------------------------------------------------
def test_rotating_mass_factor_against_derived_table(vehicle):
    """eq. (27) reproduces the shared table (computed there with J_in = 0)."""
    from dataclasses import replace

    ref = pd.read_csv(ROOT / "tests" / "data" / "maps" / "rotating_mass_factor_derived.csv")
    ref = ref[ref.gearbox.str.startswith("VECTO generic AMT_6")]
    amt0 = replace(vehicle.amt, input_inertia=0.0)
    d = [float(vehicle_mod_delta(vehicle, amt0, g)) for g in ref.gear]
    np.testing.assert_allclose(d, ref.delta, atol=6e-5)


def vehicle_mod_delta(v, amt0, g):
    return veh.rotating_mass_factor(v.body, g, amt0, v.engine, v.motor)


def test_coast_down_closed_form(vehicle):
    """With B = 0, delta m dV/dt = -(A + C V^2) has V(t) = sqrt(A/C) tan(atan(V0 sqrt(C/A)) - t sqrt(A C)/(delta m))."""
    b = vehicle.body
    assert b.road_load_b == 0
    t = np.arange(0, 120, 0.05)
    v0 = 20.0
    v = veh.speed_from_output_torque(t, np.zeros(t.size), np.zeros(t.size), v0, b)
    d = veh.rotating_mass_factor(b)
    A, C, m = b.road_load_a, b.road_load_c, b.mass
    exact = np.sqrt(A / C) * np.tan(np.arctan(v0 * np.sqrt(C / A)) - t * np.sqrt(A * C) / (d * m))
    stop = exact > 0
    np.testing.assert_allclose(v[stop], exact[stop], atol=1e-6)
    assert np.all(v[~stop] <= 1e-3)  # stopped, never reversing


def test_constant_torque_acceleration_energy(vehicle):
    """Work of the tractive force equals kinetic energy gained plus road-load work."""
    b = vehicle.body
    t = np.arange(0, 30, 0.01)
    to = np.full(t.size, 2000.0)
    v = veh.speed_from_output_torque(t, to, np.zeros(t.size), 0.0, b)
    d = veh.rotating_mass_factor(b)
    f = veh.tractive_force(to, b)
    from scipy.integrate import trapezoid

    work = trapezoid(f * v, t)
    loss = trapezoid(veh.road_load(v, b) * v, t)
    assert work == pytest.approx(0.5 * d * b.mass * v[-1] ** 2 + loss, rel=1e-4)
