"""Tests that kill mutants of hevval/metrics/energy.py (Table 5) that the other tests let survive.

Hand-computed cases on piecewise-linear power traces, for which the trapezoidal
rule is exact; docs/testing.md lists the mutants.
"""

import math

import numpy as np
import pytest

from hevval.metrics.energy import energy_stats, relative_error


def _motor_trace():
    # 0.1 s steps; motor torque 0, +200, 0, -150, 0 N m for 10 s each at 100 rad/s,
    # every change between two samples and never through zero within a step
    t = 0.1 * np.arange(500)
    torque = np.repeat([0.0, 200.0, 0.0, -150.0, 0.0], 100)
    return t, torque, np.full(500, 100.0)


def test_motor_propelling_and_generated_energy_closed_form():
    t, torque, speed = _motor_trace()
    e = energy_stats(t, {"motor.torque": torque, "motor.speed": speed})
    # 20 kW for 10 s (plus half a step up and half a step down) = 200 kJ; 15 kW for 10 s = 150 kJ
    assert e["motor_propelling"] == pytest.approx(200.0, rel=1e-12)
    assert e["motor_generated"] == pytest.approx(150.0, rel=1e-12)
    # conservation: propelling - generated = the net shaft energy
    assert e["motor_propelling"] - e["motor_generated"] == pytest.approx(
        np.trapezoid(torque * speed, t) / 1e3, rel=1e-12)


def test_battery_energies_closed_form():
    t = 0.1 * np.arange(400)
    current = np.repeat([0.0, 50.0, 0.0, -80.0], 100)  # + charging, A; through zero between samples
    voltage = np.full(400, 600.0)
    e = energy_stats(t, {"battery.current": current, "battery.voltage": voltage})
    # 30 kW in for 10 s, 48 kW out for 10 s (each with half a step up and half a step down)
    assert e["battery_stored"] == pytest.approx(300.0, rel=1e-12)
    assert e["battery_drawn"] == pytest.approx(480.0 - 0.5 * 48.0 * 0.1, rel=1e-12)  # the run ends at -80 A


@pytest.mark.parametrize("present", [("motor.torque",), ("motor.speed",), ("battery.voltage",),
                                     ("battery.current",)])
def test_half_a_power_pair_gives_nan_not_an_error(present):
    t = np.arange(10.0)
    e = energy_stats(t, {name: np.ones(10) for name in present})
    for q in ("motor_propelling", "motor_generated", "battery_stored", "battery_drawn"):
        assert math.isnan(e[q])


def test_fuel_per_100km_closed_form_and_at_standstill():
    t = np.arange(101.0)
    # 20 m/s for 100 s = 2 km; 8.35 g/s diesel for 100 s = 835 g = 1 L at 835 kg/m^3
    e = energy_stats(t, {"vehicle.speed": np.full(101, 20.0), "engine.fuel_rate": np.full(101, 8.35e-3)},
                     fuel_density=835.0)
    assert e["distance"] == pytest.approx(2.0) and e["fuel"] == pytest.approx(1.0)
    assert e["fuel_per_100km"] == pytest.approx(50.0)
    # idling on the spot: fuel is burnt, the consumption per distance is undefined
    idle = energy_stats(t, {"vehicle.speed": np.zeros(101), "engine.fuel_rate": np.full(101, 8.35e-3)})
    assert idle["fuel"] > 0 and math.isnan(idle["fuel_per_100km"])


def test_relative_error_of_a_non_finite_value_is_nan():
    assert math.isnan(relative_error(math.inf, 10.0))
    assert math.isnan(relative_error(10.0, math.inf))
    assert relative_error(12.0, 10.0) == pytest.approx(20.0)


def test_as_dict_names_the_density():
    d = energy_stats(np.arange(3.0), {"vehicle.speed": np.ones(3)}, fuel_density=820.0).as_dict()
    assert d["fuel_density_kg_per_m3"] == 820.0 and d["distance"] == pytest.approx(2e-3)
