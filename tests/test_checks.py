"""The Table-2 checks: data-driven, input-restricted, perfect on data made by their own models."""

import numpy as np
import pytest

from hevval.validation.checks import BY_NAME, CHECKS, Inputs
from hevval.models import battery
from hevval.core.run import Run
from hevval.validation.pipeline import run_check, validate


def test_checks_are_the_six_of_table_2():
    assert [c.name for c in CHECKS] == ["battery_voltage", "battery_current", "soc", "fuel_rate",
                                        "amt_torque", "vehicle_speed"]
    assert BY_NAME["amt_torque"].inputs == ("engine.throttle", "engine.speed", "clutch.position",
                                            "motor.torque", "amt.gear")


def test_inputs_view_refuses_undeclared_channels(sample_run):
    x = Inputs(sample_run, ("battery.current",), ("battery.soc",))
    assert x["battery.current"] is sample_run["battery.current"]
    with pytest.raises(KeyError, match="not an input"):
        x["battery.voltage"]
    with pytest.raises(KeyError, match="not an initial value"):
        x.initial("battery.current")


def test_missing_channels_skip_never_pass(vehicle):
    run = Run.from_arrays(np.arange(100) / 20, {"battery.current": np.ones(100)})
    r = run_check(BY_NAME["battery_voltage"], run, vehicle)
    assert r.status == "skipped" and "battery.soc" in r.reason and "battery.voltage" in r.reason
    assert r.metrics is None


def test_battery_checks_exact_on_model_data(vehicle):
    p = vehicle.battery
    t = np.arange(0, 300, 0.05)
    i = 40 * np.sin(t / 10)
    soc = battery.soc_from_current(t, i, 0.55, p)
    v = battery.terminal_voltage(i, soc, p)
    run = Run.from_arrays(t, {"battery.current": i, "battery.soc": soc, "battery.voltage": v})
    for name in ("battery_voltage", "soc"):
        m = run_check(BY_NAME[name], run, vehicle).metrics
        assert m.slope == pytest.approx(1, abs=1e-9) and m.r2 == pytest.approx(1, abs=1e-12) and m.rmse < 1e-9


def test_validate_bench_run_passes_default_gates(sample_run, vehicle):
    from hevval.metrics.gates import load_gates
    from hevval.validation.pipeline import DEFAULT_GATES

    res = validate(sample_run, vehicle, load_gates(DEFAULT_GATES))
    assert all(c.status == "ok" for c in res.checks)
    assert res.passed, [g.message for g in res.failed_gates]
    # the emulated bench is not the nominal model: voltage fits worse than SOC, as in the paper
    m = {c.name: c.metrics for c in res.checks}
    assert m["battery_voltage"].r2 < m["soc"].r2
    assert m["vehicle_speed"].r2 > 0.99
