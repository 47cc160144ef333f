"""Road-load and fuel-meter identification: known parameters from simulated data, the
emulated bench against its true parameters, the BEV against its published coast-down."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from conftest import ROOT, SAMPLE
from hevval.core.errors import HevvalInputError
from hevval.core.run import Run

TRUE_ABC = (1100.0, 5.0, 3.5)


def _vehicle_run(vehicle, source: str, seed: int = 5, minutes: float = 20.0) -> Run:
    """Drive pulses and coast-downs of the bus with road load TRUE_ABC, integrated at 200 Hz
    (eq. (26)), measured at 20 Hz with speed and torque noise."""
    from hevval.models.vehicle import speed_from_output_torque

    body = dataclasses.replace(vehicle.body, road_load_a=TRUE_ABC[0], road_load_b=TRUE_ABC[1],
                               road_load_c=TRUE_ABC[2])
    rng = np.random.default_rng(seed)
    fine = 200.0
    n = int(minutes * 60 * fine)
    t = np.arange(n) / fine
    torque = np.zeros(n)
    gear = np.zeros(n)
    k = 0
    while k < n:  # drive 20-60 s at a random torque, then coast 30-90 s in neutral
        d = int(rng.uniform(20, 60) * fine)
        torque[k:k + d] = rng.uniform(1500, 3500)
        gear[k:k + d] = 3
        k += d + int(rng.uniform(30, 90) * fine)
    v = speed_from_output_torque(t, torque, np.zeros(n), 0.0, body)
    step = int(fine / 20)
    data = {"vehicle.speed": v[::step] + rng.normal(0, 0.01, n // step), "amt.gear": gear[::step],
            "vehicle.brake_torque": np.zeros(n // step)}
    if source == "traction":
        data["amt.output_torque"] = torque[::step] + rng.normal(0, 5.0, n // step)
    return Run.from_arrays(t[::step], data)


@pytest.mark.parametrize("source", ["traction", "coastdown"])
def test_roadload_recovers_known_coefficients(vehicle, source):
    from hevval.identify.roadload import fit_roadload

    run = _vehicle_run(vehicle, source)
    ident = fit_roadload([("synth", run)], vehicle.body.mass, vehicle.body)
    assert source in ident.notes[0]
    for name, true in zip("ABC", TRUE_ABC):
        e = ident.get(name)
        assert e.lo <= true <= e.hi, e
    assert not {"A", "C"} & {e.name for e in ident.flagged()}  # intervals narrower than the values


def test_roadload_without_coastdown_names_the_run(vehicle):
    from hevval.identify.roadload import fit_roadload

    run = _vehicle_run(vehicle, "coastdown")
    run = run.with_channels({"amt.gear": np.full(len(run), 3.0)})  # never in neutral
    with pytest.raises(HevvalInputError, match="drive.csv.*no coast-down segment"):
        fit_roadload([("drive.csv", run)], vehicle.body.mass, vehicle.body)


def test_roadload_on_the_bench_against_the_true_coefficients(vehicle):
    """Traction from the torque flange: C and B land inside their intervals; A carries the
    flange's zero offset (5 N m at the output shaft is about 40 N at the wheels)."""
    from hevval import ingest
    from hevval.emulate.truth import true_parameters
    from hevval.identify.roadload import fit_roadload

    true = true_parameters(7)["body"]
    ident = fit_roadload([("ctcbc", ingest.read(SAMPLE))], true["mass"], vehicle.body)
    for name, key in (("B", "road_load_b"), ("C", "road_load_c")):
        e = ident.get(name)
        assert e.lo <= true[key] <= e.hi, e
    assert ident.get("A").value == pytest.approx(true["road_load_a"], rel=0.05)  # measured 1092 N (true 1129 N)


def test_roadload_bev_from_battery_power_against_the_published_coastdown():
    """HWFET on the dyno, battery power with fitted drive/regen efficiency and auxiliaries.
    The published A = 179.4 N, B = 0.28 N/(km/h), C = 0.0235 N/(km/h)^2 lie inside the
    intervals, which are wide (A and B flagged): over one cycle A, B, C, the efficiency
    and the auxiliary power trade against each other."""
    from hevval import ingest
    from hevval.identify.roadload import fit_roadload

    bev = ROOT / "datasets" / "realdata" / "motives_bev"
    run = ingest.read(bev / "07_HWYFET_1.csv.gz", mapping=bev / "mapping.toml")
    ident = fit_roadload([("hwfet", run)], 1919.0)
    published = {"A": 179.4, "B": 0.28 * 3.6, "C": 0.0235 * 3.6 ** 2}
    for name, value in published.items():
        e = ident.get(name)
        assert e.lo <= value <= e.hi, e
    assert {e.name for e in ident.flagged()} >= {"A", "B"}
    eff = ident.get("drive_efficiency").value
    assert 0.85 < eff < 0.95  # measured 0.922
    a, b, c = (ident.get(k).value for k in "ABC")
    v = 80 / 3.6
    # measured: 260 N at 80 km/h against the published curve's 352 N (26 % low)
    assert a + b * v + c * v * v == pytest.approx(179.4 + 0.28 * 80 + 0.0235 * 80 ** 2, rel=0.30)


# -- fuel meter -------------------------------------------------------------------------

def _throttle_steps(rng, hold: int):
    """10 min at 20 Hz of random throttle steps held ``hold`` samples and speed steps held 200,
    with a zero fuel-rate channel to be filled in; (run, samples)."""
    n = 20 * 600
    steps = np.repeat(rng.uniform(0.05, 1.0, n // hold + 1), hold)[:n]
    speed = np.repeat(rng.uniform(90, 220, n // 200 + 1), 200)[:n]
    return Run.from_arrays(np.arange(n) / 20.0, {"engine.throttle": steps, "engine.speed": speed,
                                                 "engine.fuel_rate": np.zeros(n)}), n


def test_fuel_meter_recovers_known_lag_and_scale_from_noisy_data(vehicle):
    from hevval.identify.fuel_meter import _model_rate, fit_fuel_meter
    from hevval.models.dynamics import first_order_lag

    rng = np.random.default_rng(2)
    run, n = _throttle_steps(rng, 100)
    true = first_order_lag(0.97 * _model_rate(run, vehicle), 0.05, 1.3, initial=0.0)
    run = run.with_channels({"engine.fuel_rate": true + rng.normal(0, 2e-5, n)})
    ident = fit_fuel_meter([("synth", run)], vehicle)
    tau, scale = ident.get("time_constant"), ident.get("map_scale")
    assert tau.lo <= 1.3 <= tau.hi and scale.lo <= 0.97 <= scale.hi, (tau, scale)


def test_fuel_meter_tells_dead_time_from_lag(vehicle):
    """A known dead time (0.3 s, a fractional 6 samples at 20 Hz) and lag (0.8 s) are recovered
    apart, and the map scale with them; a dead time fitted as lag would bias it."""
    from hevval.identify.fuel_meter import _model_rate, fit_fuel_meter
    from hevval.models.dynamics import dead_time, first_order_lag

    rng = np.random.default_rng(5)
    run, n = _throttle_steps(rng, 37)
    m = 1.02 * _model_rate(run, vehicle)
    true = first_order_lag(dead_time(m, 0.05, 0.3), 0.05, 0.8, initial=float(m[0]))
    ident = fit_fuel_meter([("synth", run.with_channels({"engine.fuel_rate": true + rng.normal(0, 2e-5, n)}))],
                           vehicle)
    tau, d, scale = ident.get("time_constant"), ident.get("dead_time"), ident.get("map_scale")
    assert tau.lo <= 0.8 <= tau.hi and d.lo <= 0.3 <= d.hi and scale.lo <= 1.02 <= scale.hi, (tau, d, scale)


def test_dead_time_is_a_fractional_shift():
    from hevval.models.dynamics import dead_time

    u = np.array([0.0, 0.0, 1.0, 1.0, 1.0, 3.0])
    np.testing.assert_allclose(dead_time(u, 0.1, 0.15), [0.0, 0.0, 0.0, 0.5, 1.0, 1.0])
    np.testing.assert_array_equal(dead_time(u, 0.1, 0.0), u)
    x = np.sin(np.arange(200) * 0.05)
    np.testing.assert_allclose(dead_time(x, 0.01, 0.2)[20:], x[:-20], atol=1e-12)


def test_bad_fuel_meter_values_are_refused(tmp_path, cli):
    import shutil

    from conftest import SAMPLE

    veh = tmp_path / "veh"
    shutil.copytree(ROOT / "datasets" / "vehicles" / "reference_bus", veh)
    with open(veh / "vehicle.toml", "a") as f:
        f.write('\n[fuel_meter]\ndead_time_s = -0.1\n')
    code, out, err = cli("validate", SAMPLE, "--vehicle", veh, "--checks", "fuel_rate")
    assert code == 2 and "dead_time_s" in err and "vehicle.toml" in err, (code, err)


def test_fuel_meter_recovers_the_emulators_lag(vehicle):
    """The meter's time constant within 5 % (issue 11 asked for 20 %) and the DAQ's 0.15 s clock
    offset as the dead time (fitted as lag, it biased the map scale by 3 %).  The map scale lands within 1 % of the true fuel-map factor, not
    inside its interval: the full-load spread (-0.45 %) shifts the torque it is applied at."""
    from hevval import ingest
    from hevval.emulate.truth import true_parameters
    from hevval.identify.fuel_meter import fit_fuel_meter

    true = true_parameters(7)["fuel"]
    ident = fit_fuel_meter([("ctcbc", ingest.read(SAMPLE))], vehicle)
    tau = ident.get("time_constant").value
    # the lag and the dead time apart: measured 0.457 s (the meter's 0.455 s, a 1 s rise time) and
    # 0.128 s (the DAQ clock's 0.15 s)
    assert tau == pytest.approx(true["meter_lag"], rel=0.05)
    assert ident.get("dead_time").value == pytest.approx(true["clock_offset"], abs=0.05)
    assert ident.get("map_scale").value == pytest.approx(true["map_factor"], rel=0.01)


def test_cli_fuel_meter_and_roadload_write_and_score(cli, tmp_path):
    hwfet = ROOT / "datasets" / "bench" / "hwfet_bench.mcap"
    bus = ROOT / "datasets" / "vehicles" / "reference_bus"
    code, out, err = cli("identify", "fuel-meter", SAMPLE, "--base", bus, "-o", tmp_path / "fm", "--test", hwfet,
                         "--json", tmp_path / "fm.json")
    assert code == 0, err
    assert "time_constant" in out and "hwfet_bench.mcap" in out
    import json

    test = next(r for r in json.loads((tmp_path / "fm.json").read_text())["runs_table"] if r["role"] == "test")
    # the fuel_rate check through the identified meter lag: measured R^2 0.9991 (nominal bus 0.70)
    assert test["check"] == "fuel_rate" and test["r2"] > 0.99
    from hevval.core.errors import read_toml

    doc = read_toml(tmp_path / "fm" / "vehicle.toml", "vehicle")
    assert 0.4 < doc["fuel_meter"]["time_constant_s"] < 0.5 and 0.05 < doc["fuel_meter"]["dead_time_s"] < 0.25
    assert doc["engine"]["fuel_map"] == "identified_engine_fuel_map.csv"
    assert set(doc) >= {"engine", "motor", "battery", "clutch", "amt", "body", "provenance"}
    code, _, err = cli("identify", "roadload", SAMPLE, "-o", tmp_path / "rl")
    assert code == 2 and "--base" in err
