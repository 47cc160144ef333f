"""Tests that kill mutants of hevval/validation/checks.py and hevval/validation/pipeline.py that the other tests let survive:
check selection, the channels a check needs when an initial value is given, skipping with
the reason, and which gates a validation evaluates.  References: Table 2 and eq. (8)/(11)
evaluated directly with the battery model."""

from dataclasses import replace

import numpy as np
import pytest

from hevval.validation.checks import BY_NAME, CHECKS, Inputs, select
from hevval.core.errors import HevvalInputError
from hevval.metrics.gates import GateSet, load_gates
from hevval.models import battery
from hevval.core.run import Run
from hevval.validation.pipeline import DEFAULT_GATES, run_check, validate


def test_select_keeps_table_2_order_whatever_the_order_given():
    assert [c.name for c in select("soc, battery_voltage")] == ["battery_voltage", "soc"]
    assert [c.name for c in select(["vehicle_speed", " fuel_rate ", ""])] == ["fuel_rate", "vehicle_speed"]
    assert select("soc,soc") == (BY_NAME["soc"],)
    assert select([]) == CHECKS and select("") == CHECKS


def test_select_names_every_unknown_check_and_the_known_ones():
    with pytest.raises(HevvalInputError) as e:
        select("soc,bogus,nope")
    msg = str(e.value)
    assert "bogus, nope" in msg and all(c.name in msg for c in CHECKS)


def test_channels_needed_with_a_given_initial_value():
    bv, soc, speed = BY_NAME["battery_voltage"], BY_NAME["soc"], BY_NAME["vehicle_speed"]
    assert bv.required == ("battery.current", "battery.soc", "battery.voltage")
    assert bv.channels_needed() == bv.required
    # the measured SOC is only the initial value of battery_voltage: given, it is not needed
    assert bv.channels_needed({"battery.soc": 0.5}) == ("battery.current", "battery.voltage")
    # ... but it stays needed where it is the measured output
    assert soc.channels_needed({"battery.soc": 0.5}) == ("battery.current", "battery.soc")
    assert speed.channels_needed({"battery.soc": 0.5}) == speed.required


def _battery_run(vehicle, soc0=0.6, n=400, with_soc=True):
    p = vehicle.battery
    t = np.arange(n) * 0.05
    i = 60 * np.sin(t / 3)
    soc = battery.soc_from_current(t, i, soc0, p)
    ch = {"battery.current": i, "battery.voltage": battery.terminal_voltage(i, soc, p)}
    if with_soc:
        ch["battery.soc"] = soc
    return Run.from_arrays(t, ch)


def test_inputs_prefers_a_given_initial_value_and_refuses_undeclared_ones(vehicle):
    run = _battery_run(vehicle)
    x = Inputs(run, ("battery.current",), ("battery.soc",), {"battery.soc": 0.25})
    assert x.initial("battery.soc") == 0.25 and x.rate == pytest.approx(20.0) and x.t is run.t
    assert Inputs(run, ("battery.current",), ("battery.soc",)).initial("battery.soc") == pytest.approx(0.6)
    with pytest.raises(KeyError):
        x.initial("battery.current")
    with pytest.raises(KeyError):
        x["battery.voltage"]


def test_run_check_skips_with_the_reason(vehicle):
    run = _battery_run(vehicle, with_soc=False)
    r = run_check(BY_NAME["battery_voltage"], run, replace(vehicle, battery=None))
    assert (r.status, r.reason) == ("skipped", "vehicle has no [battery]")
    r = run_check(BY_NAME["battery_current"], run, replace(vehicle, battery=None, motor=None))
    assert r.reason == "vehicle has no [motor], [battery]"
    r = run_check(BY_NAME["fuel_rate"], run, vehicle)
    assert r.reason == "missing channel(s): engine.throttle, engine.speed, engine.fuel_rate"
    assert r.metrics is None and r.unit == "kg/s"


def test_run_check_passes_only_the_checks_own_initial_values(vehicle):
    run = _battery_run(vehicle, soc0=0.6)
    # a given vehicle.speed is not an initial value of battery_voltage and must be ignored
    r = run_check(BY_NAME["battery_voltage"], run, vehicle, {"battery.soc": 0.6, "vehicle.speed": 3.0})
    assert r.status == "ok" and r.metrics.rmse < 1e-9 and r.metrics.lag_s == 0.0
    # eq. (11) from the given SOC: the simulated SOC is the measured one shifted by the difference
    r = run_check(BY_NAME["soc"], run, vehicle, {"battery.soc": 0.5})
    assert r.simulation - r.experiment == pytest.approx(np.full(len(run), -0.1), abs=1e-12)


def test_validate_evaluates_the_gates_of_the_chosen_checks_only(vehicle):
    run = _battery_run(vehicle)
    gates = load_gates(DEFAULT_GATES, {c.name for c in CHECKS})
    res = validate(run, vehicle, gates, checks=select("battery_voltage,soc"))
    assert {g.check for g in res.gates} == {"battery_voltage", "soc"}
    assert all(g.status == "pass" for g in res.gates) and res.passed
    assert res.gates_source == str(DEFAULT_GATES)
    # without gates: no verdicts, no source
    bare = validate(run, vehicle, None, checks=select("soc"))
    assert bare.gates == [] and bare.gates_source is None and res.initial == ()


def test_drivability_is_computed_only_with_a_speed_of_3_samples_or_more(vehicle):
    def run_of(n):
        t = np.arange(n) * 0.05
        return Run.from_arrays(t, {"vehicle.speed": np.linspace(0, 1, n)})

    assert "drivability" in validate(run_of(3), vehicle, GateSet({}, {}), checks=()).extras
    assert "drivability" not in validate(run_of(2), vehicle, GateSet({}, {}), checks=()).extras
    assert "drivability" not in validate(_battery_run(vehicle), vehicle, None, checks=()).extras


def test_a_delayed_measurement_shows_as_a_negative_lag_in_seconds(vehicle):
    run = _battery_run(vehicle)
    late = Run.from_arrays(run.t, {"battery.current": run["battery.current"], "battery.soc": run["battery.soc"],
                                   "battery.voltage": np.concatenate([np.full(4, run["battery.voltage"][0]),
                                                                      run["battery.voltage"][:-4]])})
    # the measurement is 4 samples (0.2 s at 20 Hz) late: the simulation leads it
    assert run_check(BY_NAME["battery_voltage"], late, vehicle).metrics.lag_s == pytest.approx(-0.2)


def test_validation_result_carries_the_runs_provenance(vehicle, sample_run):
    import datetime as dt

    from hevval import __version__
    res = validate(sample_run, vehicle, GateSet({}, {}, on_skipped="fail"), checks=select("soc"))
    assert (res.source, res.sha256, res.start_time) == (sample_run.meta.source, sample_run.meta.sha256,
                                                         sample_run.meta.start_time)
    assert res.source and res.sha256 and res.run is sample_run
    assert res.hevval_version == __version__ and res.vehicle_path == vehicle.path and vehicle.path
    assert dt.datetime.fromisoformat(res.created).utcoffset() == dt.timedelta(0)
    assert res.extras["drivability"].events is not None  # a Drivability, not a placeholder


def test_a_skipped_checks_gates_say_why(vehicle):
    run = _battery_run(vehicle, with_soc=False)
    gates = load_gates(DEFAULT_GATES, {c.name for c in CHECKS})
    res = validate(run, vehicle, gates, checks=select("soc"))
    assert res.gates and all("missing channel(s): battery.soc" in g.message for g in res.gates)


def test_validate_file_checks_soc0_and_gates_before_reading(tmp_path):
    from hevval.validation.pipeline import validate_file

    missing = tmp_path / "no_such_log.csv"
    with pytest.raises(HevvalInputError, match="outside"):
        validate_file(missing, soc0=1.5)
    with pytest.raises(HevvalInputError, match="outside"):
        validate_file(missing, soc0=2)  # an int is a number too
    bad = tmp_path / "g.toml"
    bad.write_text("[socc]\nr2 = { min = 0.5 }\n")
    with pytest.raises(HevvalInputError, match=r"unknown check \[socc\]"):
        validate_file(missing, gates_path=bad)


def test_validate_file_applies_a_numeric_soc0_and_the_rate():
    from conftest import SAMPLE_CSV
    from hevval.validation.pipeline import validate_file

    a = validate_file(SAMPLE_CSV, checks="battery_voltage", rate=10.0)
    b = validate_file(SAMPLE_CSV, checks="battery_voltage", rate=10.0, soc0=0.3)
    assert a.rate == pytest.approx(10.0) and a.initial == ()
    assert b.initial[0].value == 0.3
    assert b.check("battery_voltage").metrics.rmse > a.check("battery_voltage").metrics.rmse


def test_amt_torque_check_composes_eqs_2_and_13_to_16_with_the_inertial_torques(vehicle):
    # engine at 60 % throttle, speed rising at a constant 5 rad/s^2, clutch fully closed,
    # 3rd gear, motor adding 150 N m: locked, so the output torque is
    # i_g eta (T_e - J_e a + T_m - (J_in + J_m) a), eqs. (2), (13)-(16)
    p_e, p_c, p_a, p_m = vehicle.engine, vehicle.clutch, vehicle.amt, vehicle.motor
    t = np.arange(0, 20, 0.05)
    alpha = 5.0
    w = 100.0 + alpha * t
    x = float(p_c.torque_curve.x[np.argmax(p_c.torque_curve.y)])
    run = Run.from_arrays(t, {"engine.throttle": np.full(t.size, 0.6), "engine.speed": w,
                              "clutch.position": np.full(t.size, x), "motor.torque": np.full(t.size, 150.0),
                              "amt.gear": np.full(t.size, 3.0), "amt.output_torque": np.zeros(t.size)})
    t_e = p_e.motoring(w) + 0.6 * (p_e.full_load(w) - p_e.motoring(w))
    t_in = t_e - p_e.inertia * alpha + 150.0 - (p_a.input_inertia + p_m.inertia) * alpha
    k = 2  # gear 3: gears are numbered from 1
    want = p_a.ratios[k] * p_a.efficiencies[k] * t_in
    sim = run_check(BY_NAME["amt_torque"], run, vehicle).simulation
    inner = slice(40, -40)  # away from the ends of the zero-phase derivative filter
    assert np.all(t_in > 0)
    np.testing.assert_allclose(sim[inner], want[inner], rtol=1e-6)


def test_battery_current_check_draws_the_auxiliaries_from_the_pack(vehicle):
    # eq. (10) with + = charging: the auxiliaries' power P_aux adds a discharge current -P_aux / V_b
    t = np.arange(0, 5, 0.05)
    v_b = 600.0 + 10 * np.sin(t)
    run = Run.from_arrays(t, {"motor.torque": 200 * np.sin(t), "motor.speed": np.full(t.size, 150.0),
                              "battery.voltage": v_b, "battery.current": np.zeros(t.size)})
    def current(aux):
        veh = replace(vehicle, battery=replace(vehicle.battery, aux_power=aux))
        return run_check(BY_NAME["battery_current"], run, veh).simulation

    np.testing.assert_allclose(current(3000.0) - current(0.0), -3000.0 / v_b, rtol=1e-12)
