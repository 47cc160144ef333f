"""``hevval identify battery`` on the emulated bench: CTCBC -> HWFET held out, against the
nominal reference bus and the emulator's true parameters (seed 7, hevval.emulate.truth)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import ROOT, SAMPLE

HWFET = ROOT / "datasets" / "bench" / "hwfet_bench.mcap"
BUS = ROOT / "datasets" / "vehicles" / "reference_bus"


@pytest.fixture(scope="module")
def rc1_job(tmp_path_factory):
    from hevval.identify.job import identify_files

    out = tmp_path_factory.mktemp("rc1") / "veh"
    return identify_files("battery", [SAMPLE], out, [HWFET], base=BUS, model="rc1")


@pytest.fixture(scope="module")
def rc2_job(tmp_path_factory):
    from hevval.identify.job import identify_files

    out = tmp_path_factory.mktemp("rc2") / "veh"
    return identify_files("battery", [SAMPLE], out, [HWFET], base=BUS, model="rc2")


@pytest.fixture(scope="module")
def truth():
    from hevval.emulate.truth import true_parameters

    return true_parameters(7)


def _row(job, role):
    return next(r for r in job.rows if r.role == role)


def test_bench_rc1_beats_the_nominal_bus_on_the_held_out_run(rc1_job, vehicle):
    from hevval import ingest
    from hevval.validation.checks import BY_NAME
    from hevval.validation.pipeline import run_check

    nominal = run_check(BY_NAME["battery_voltage"], ingest.read(HWFET), vehicle).metrics
    test = _row(rc1_job, "test")
    assert test.run == "hwfet_bench.mcap"
    # measured: rc1 0.9951 / 2.81 V against the nominal bus's 0.9633 / 4.41 V
    assert test.r2 > nominal.r2 + 0.02 and test.rmse < 0.7 * nominal.rmse
    assert test.r2 > 0.99 and _row(rc1_job, "train").r2 > 0.995


def test_bench_battery_lands_on_the_true_parameters(rc2_job, truth):
    """rc2 is the emulator's structure (plus a +-0.45 V hysteresis no identified model has).
    The capacity lands within the current sensor's gain tolerance (+-0.3 %, hevval/emulate/sensors.py;
    its interval counts the noise only: measured 11.204 Ah against the true 11.221 Ah); the
    resistances and tau1 within a few per cent but outside their (noise-only) intervals, and
    tau2 absorbs the hysteresis' slow drift."""
    b = truth["battery"]
    ident = rc2_job.identified
    cap = ident.get("capacity")
    assert cap.value == pytest.approx(b["capacity"] / 3600, rel=0.003)
    tau1, tau2 = ident.get("tau1"), ident.get("tau2")
    assert tau1.value == pytest.approx(b["tau1"], rel=0.03)  # measured 1.523 s (true 1.5)
    assert tau2.value == pytest.approx(b["tau2"], rel=0.15)  # measured 53.2 s (true 60)
    for e in ident.estimates:
        if e.name.startswith(("r0_", "r1_")):
            true = float(np.interp(e.at, b["soc"], b[e.name.split("@")[0]]))
            assert e.value == pytest.approx(true, rel=0.10), e
    assert rc2_job.rows[1].r2 > 0.998


def test_partial_directory_holds_only_what_was_identified(tmp_path):
    from hevval.identify.job import identify_files
    from hevval.models.battery import branches_of
    from hevval.models.params import load_vehicle

    from hevval.core.errors import read_toml

    out = tmp_path / "veh"
    job = identify_files("battery", [SAMPLE], out, model="rc1")
    doc = read_toml(out / "vehicle.toml", "vehicle")
    assert set(doc) == {"name", "battery", "provenance"}
    assert set(doc["provenance"]) == {"battery"}
    prov = doc["provenance"]["battery"]
    assert prov["runs"] == ["ctcbc_bench.mcap"]
    for p in prov["parameters"]:
        assert {"name", "value", "unit", "lo", "hi", "measured", "wide"} <= set(p)
        assert p["lo"] <= p["value"] <= p["hi"]
    v = load_vehicle(out)
    rc = branches_of(v)
    assert rc.model == "rc1" and rc.tau[0] == pytest.approx(job.identified.get("tau1").value, rel=1e-6)
    assert sorted(x.name for x in out.iterdir()) == ["identified_battery.csv", "identified_battery_rc.csv",
                                                       "vehicle.toml"]


def test_cli_test_table_matches_validate_run_separately(cli, tmp_path):
    out = tmp_path / "veh"
    code, text, err = cli("identify", "battery", SAMPLE, "-o", out, "--model", "rc1", "--test", HWFET,
                          "--json", tmp_path / "fit.json", "--html", tmp_path / "fit.html")
    assert code == 0, err
    assert "hwfet_bench.mcap" in text and "test" in text
    fit = json.loads((tmp_path / "fit.json").read_text())
    assert "<table>" in (tmp_path / "fit.html").read_text()
    for row in fit["runs_table"]:
        path = SAMPLE if row["run"] == SAMPLE.name else HWFET
        code, _, err = cli("validate", path, "--vehicle", out, "--checks", "battery_voltage", "-q",
                           "--json", tmp_path / "v.json")
        assert code in (0, 1), err
        m = next(c for c in json.loads((tmp_path / "v.json").read_text())["checks"]
                 if c["name"] == "battery_voltage")["metrics"]
        for k, j in (("a", "slope"), ("b", "offset"), ("r2", "r2"), ("sdfe", "sdfe"), ("rmse", "rmse")):
            assert row[k] == pytest.approx(m[j], rel=1e-12, abs=1e-12), (row["run"], k)


def test_cli_refuses_an_existing_output_unless_forced(cli, tmp_path):
    out = tmp_path / "veh"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    code, _, err = cli("identify", "battery", SAMPLE, "-o", out, "--model", "rint")
    assert code == 2 and "output exists" in err and "--force" in err
    assert (out / "keep.txt").read_text() == "mine"
    code, _, err = cli("identify", "battery", SAMPLE, "-o", BUS, "--base", BUS, "--force")
    assert code == 2 and "not the input vehicle" in err
    code, _, err = cli("identify", "battery", SAMPLE, "-o", out, "--model", "rint", "--force")
    assert code == 0, err
    assert not (out / "keep.txt").exists() and (out / "vehicle.toml").exists()


def test_cli_flat_run_exit_2_names_the_run(cli, tmp_path):
    from hevval import ingest
    run = ingest.read(SAMPLE).window(0.0, 30.0)
    p = tmp_path / "short.csv"
    ingest.write(run, p)
    code, _, err = cli("identify", "battery", p, "-o", tmp_path / "veh")
    assert code == 2 and "short.csv" in err and "too short" in err and "Traceback" not in err
    assert not (tmp_path / "veh").exists()


def test_simulate_runs_an_identified_rc2_vehicle(cli, tmp_path):
    """The identify round trip: a vehicle written by ``identify battery --model rc2`` simulates
    (the RC battery in the loop, hevval/sim/battery_rc.py) and its pack is not the R-int one."""
    out = tmp_path / "veh"
    code, _, err = cli("identify", "battery", SAMPLE, "-o", out, "--base", BUS, "--model", "rc2")
    assert code == 0, err
    code, _, err = cli("simulate", "--cycle", "ece15", "--vehicle", out, "-o", tmp_path / "sim.csv")
    assert code == 0, err
    from hevval.sim import layout as L
    from hevval.sim.simulate import setup

    assert setup(str(out)).P[L.P_N_BRANCHES] == 2.0


@pytest.mark.parametrize("edit, message", [
    (('model = "rc1"', 'model = "rc3"'), "model = 'rc3': expected one of rint, rc1, rc2"),
    (("tau1_s =", "tau9_s ="), "unknown key 'tau9_s'"),  # misspelt: refused by name (issue 20 item 4)
    (("tau1_s =", "tau1_s = -1.0 #"), "needs a positive 'tau1_s'"),
    (('rc_table = "identified_battery_rc.csv"', ""), "needs 'rc_table'"),
])
def test_validate_refuses_a_bad_rc_battery_naming_the_file(cli, tmp_path, edit, message):
    from hevval.identify.battery import BatteryRun, battery_output, fit_battery
    from hevval.identify.writer import write_vehicle_dir
    from hevval import ingest
    run = BatteryRun.from_run(ingest.read(SAMPLE).window(0, 300), "ctcbc")
    fit = fit_battery([run], "rc1")
    sections, files = battery_output(fit, [run])
    out = write_vehicle_dir(tmp_path / "veh", sections, files, [fit.identified])
    toml = out / "vehicle.toml"
    toml.write_text(toml.read_text().replace(*edit))
    code, _, err = cli("validate", SAMPLE, "--vehicle", out, "--checks", "battery_voltage", "-q")
    assert code == 2 and str(toml) in err and message in err
