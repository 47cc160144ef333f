"""Tests that kill mutants of hevval/validation/initial.py (--soc0, inversion of eq. (8)) that the other tests let survive.

The references are the table itself (at its knots eq. (8) is read off directly)
and a hand-made two-knot battery whose inversion is a closed form.
"""

from dataclasses import replace

import numpy as np
import pytest

from hevval.core.errors import HevvalInputError
from hevval.validation.initial import OCV, SOC, InitialValue, parse_soc0, resolve_soc0, soc_from_voltage
from hevval.models import battery
from hevval.core.run import Run


@pytest.mark.parametrize("text, value", [("0", 0.0), ("1", 1.0), ("0%", 0.0), ("100%", 1.0), (" 82% ", 0.82),
                                         ("0.5", 0.5), (" OCV ", OCV), ("Ocv", OCV)])
def test_soc0_accepts_the_closed_range_and_ocv_in_any_case(text, value):
    assert parse_soc0(text) == pytest.approx(value) if value != OCV else parse_soc0(text) == OCV


@pytest.mark.parametrize("text", ["1.0001", "-0.0001", "100.1%", "-1%", "abc", "", "%"])
def test_soc0_refuses_everything_else(text):
    with pytest.raises(HevvalInputError, match="--soc0"):
        parse_soc0(text)


def test_soc0_number_and_none_pass_through():
    assert parse_soc0(None) is None and parse_soc0(0.25) == 0.25
    with pytest.raises(HevvalInputError, match="outside"):
        parse_soc0(1.5)


def test_inversion_at_the_table_ends_and_knots(vehicle):
    p = vehicle.battery
    for current in (0.0, -120.0, 60.0):
        g = battery.terminal_voltage(np.full(p.soc.shape, current), p.soc, p)
        # the ends are inside the closed range, every knot maps back onto its SOC
        for k in range(p.soc.size):
            assert soc_from_voltage(float(g[k]), current, p) == pytest.approx(p.soc[k], abs=1e-12)
        for v in (float(g[0]) - 1e-6, float(g[-1]) + 1e-6):
            with pytest.raises(HevvalInputError, match="outside"):
                soc_from_voltage(v, current, p)


def test_a_table_with_one_flat_step_is_not_invertible(vehicle):
    p = vehicle.battery
    ocv = p.ocv.copy()
    ocv[3] = ocv[2]  # V_oc equal at two knots: SOC between them is not determined
    flat = replace(p, ocv=ocv, r_charge=np.zeros_like(p.r_charge), r_discharge=np.zeros_like(p.r_discharge))
    with pytest.raises(HevvalInputError, match="does not rise"):
        soc_from_voltage(float(ocv[0] + ocv[-1]) / 2, 0.0, flat)


def _run(current0=0.0, with_voltage=True):
    t = np.arange(0.0, 5.0, 0.05)
    ch = {"battery.current": np.full(t.size, current0)}
    if with_voltage:
        ch["battery.voltage"] = np.full(t.size, 600.0)
    return Run.from_arrays(t, ch)


def test_resolve_soc0_number_none_and_what_ocv_needs(vehicle):
    assert resolve_soc0(None, _run(), vehicle) is None
    given = resolve_soc0(0.3, _run(), vehicle)
    assert given == InitialValue(SOC, 0.3, "given (--soc0)")
    assert given.as_dict() == {"channel": SOC, "value": 0.3, "how": "given (--soc0)"}
    # ocv without a [battery] or without the voltage: nothing to invert, the check skips
    assert resolve_soc0(OCV, _run(), replace(vehicle, battery=None)) is None
    assert resolve_soc0(OCV, _run(with_voltage=False), vehicle) is None


def test_resolve_soc0_ocv_uses_the_first_sample(vehicle):
    p = vehicle.battery
    v0 = float(battery.terminal_voltage(-50.0, 0.62, p))
    t = np.arange(0.0, 5.0, 0.05)
    i = np.full(t.size, -50.0)
    i[1:] = 80.0  # later samples must not matter
    v = np.full(t.size, v0 + 30.0)
    v[0] = v0
    got = resolve_soc0(OCV, Run.from_arrays(t, {"battery.current": i, "battery.voltage": v}), vehicle)
    assert got.channel == SOC and got.value == pytest.approx(0.62, abs=1e-10)
    assert "eq. (8)" in got.how


def test_refusals_name_the_vehicle_file_and_the_table_range(vehicle):
    p = vehicle.battery
    g = battery.terminal_voltage(np.zeros(p.soc.shape), p.soc, p)
    with pytest.raises(HevvalInputError) as e:
        soc_from_voltage(float(g[-1]) + 5.0, 0.0, p, "veh/vehicle.toml")
    assert e.value.path == "veh/vehicle.toml"
    assert f"{g[0]:.6g}..{g[-1]:.6g} V" in e.value.what
    flat = replace(p, ocv=np.full_like(p.ocv, 330.0))
    with pytest.raises(HevvalInputError) as e:
        soc_from_voltage(330.0, 0.0, flat, "veh/vehicle.toml")
    assert e.value.path == "veh/vehicle.toml" and "[battery]" in e.value.what
    # through resolve_soc0 the path is the vehicle's own
    t = np.arange(0.0, 1.0, 0.05)
    run = Run.from_arrays(t, {"battery.current": np.zeros(t.size), "battery.voltage": np.full(t.size, 1e4)})
    with pytest.raises(HevvalInputError) as e:
        resolve_soc0(OCV, run, vehicle)
    assert e.value.path == vehicle.path and vehicle.path
