"""Road load, second round (issue 20, item 12): A, B, C >= 0 by bounded least squares, no
output folder left behind by a job that fails, the documented HWFET example reproducible
by the CLI, and a battery-electric run without torque channels scored from battery power.

Before: on a single real cycle the unconstrained fit gave A or B < 0, `identify roadload`
wrote the folder, the loader then refused it (exit 2), and a re-run was refused because the
folder existed."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
from typer.testing import CliRunner

from conftest import ROOT
from hevval import ingest
from hevval.cli import app

BEV = ROOT / "datasets" / "realdata" / "motives_bev"
BASE = ROOT / "datasets" / "vehicles" / "motives_bev"
HWFET, NYCC = BEV / "07_HWYFET_1.csv.gz", BEV / "10_NYCC_1.csv.gz"


def _cli(*args):
    res = CliRunner().invoke(app, [str(a) for a in args])
    return res.exit_code, res.stdout, res.stderr


@pytest.mark.parametrize("train, test", [(HWFET, NYCC), (NYCC, HWFET)])
def test_each_real_cycle_gives_a_vehicle_its_loader_takes_and_a_held_out_score(tmp_path, train, test):
    out = tmp_path / "rl"
    code, stdout, err = _cli("identify", "roadload", train, "--mapping", BEV / "mapping.toml", "--base", BASE,
                             "--mass-kg", 1919, "-o", out, "--test", test, "--json", tmp_path / "fit.json")
    assert code == 0, err
    doc = tomllib.loads((out / "vehicle.toml").read_text())
    drive = doc["electric_drive"]
    for k in ("road_load_A_N", "road_load_B_N_per_mps", "road_load_C_N_per_mps2", "aux_power_W"):
        assert drive[k] >= 0, (k, drive[k])
    assert 0 < drive["drive_efficiency"] <= 1 and 0 < drive["regen_efficiency"] <= 1
    from hevval.models.params import load_vehicle

    load_vehicle(out)  # what the job wrote, its loader takes
    import json

    rows = {r["role"]: r for r in json.loads((tmp_path / "fit.json").read_text())["runs_table"]}
    assert rows["train"]["check"] == rows["test"]["check"] == "battery_power"
    # measured: train 0.9979 / 0.9807, held out on the other cycle 0.9758 / 0.9734
    assert rows["train"]["r2"] > 0.97 and rows["test"]["r2"] > 0.95, rows


def test_the_documented_hwfet_example_runs_from_the_cli_as_documented(tmp_path):
    """docs/identify.md: the command, and the figures it prints."""
    text = (ROOT / "docs" / "identify.md").read_text()
    cmd = next(ln for ln in text.splitlines() if ln.startswith("hevval identify roadload datasets/realdata"))
    args = cmd.split()[1:]
    args[args.index("-o") + 1] = str(tmp_path / "bev_roadload")
    import os

    cwd = os.getcwd()
    os.chdir(ROOT)  # the documented paths are relative to the repository
    try:
        code, stdout, err = _cli(*args)
    finally:
        os.chdir(cwd)
    assert code == 0, err
    vals = {ln.split()[0]: float(ln.split()[1]) for ln in stdout.splitlines()
            if ln.split() and ln.split()[0] in ("A", "B", "C", "drive_efficiency", "aux_power")}
    assert f"A {vals['A']:.0f} N" in text and f"C {vals['C']:.2f} N/(m/s)²" in text
    assert f"drive efficiency {vals['drive_efficiency']:.3f}" in text and vals["B"] == 0.0
    assert f"auxiliaries {vals['aux_power'] / 1000:.1f} kW" in text


def test_a_failing_job_leaves_no_folder_and_a_rerun_is_not_refused(tmp_path, monkeypatch):
    """The old defect put back: an unconstrained fit that gives A < 0.  The vehicle is checked
    by its loader before it is put in place: exit 2, nothing written, and the next run works."""
    from hevval.identify import roadload
    from hevval.identify.params import Estimate

    real = roadload.fit_roadload

    def negative(*a, **k):
        ident = real(*a, **k)
        ident.estimates[0] = Estimate("A", -72.0, "N", -300.0, 150.0)
        return ident

    out = tmp_path / "rl"
    body_base = tmp_path / "base"
    import shutil

    shutil.copytree(BASE, body_base)
    (body_base / "vehicle.toml").write_text((body_base / "vehicle.toml").read_text() + (
        "\n[body]\nmass_kg = 1919.0\nwheel_radius_m = 0.33\nwheel_inertia_kgm2 = 4.0\nroad_load_A_N = 179.4\n"
        "road_load_B_N_per_mps = 1.008\nroad_load_C_N_per_mps2 = 0.3046\nfinal_drive_ratio = 9.0\n"
        "final_drive_efficiency = 0.97\n"))
    monkeypatch.setattr(roadload, "fit_roadload", negative)
    args = ("identify", "roadload", HWFET, "--mapping", BEV / "mapping.toml", "--base", body_base, "-o", out)
    code, _, err = _cli(*args)
    assert code == 2 and "would not load, nothing written" in err and "road_load_A_N" in err, err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["base"]  # no temporary folder
    monkeypatch.setattr(roadload, "fit_roadload", real)
    code, _, err = _cli(*args)
    assert code == 0, err  # before: refused, the folder of the failed run being in the way
    doc = tomllib.loads((out / "vehicle.toml").read_text())
    assert doc["body"]["road_load_A_N"] == doc["electric_drive"]["road_load_A_N"] >= 0


def test_bounded_fit_equals_the_fit_without_the_term_held_at_its_bound():
    """Synthetic coast-down balance with B = 0 and noise that drives the unconstrained B below
    zero: the bounded B is 0 and A, C equal the least-squares fit without B (the KKT solution),
    computed by numpy."""
    from hevval.identify.roadload import _bounded

    rng = np.random.default_rng(4)
    v = rng.uniform(2, 30, 400)
    x = np.column_stack([np.ones_like(v), v, v * v])
    for seed in range(50):
        y = 150 + 0.0 * v + 0.35 * v * v + np.random.default_rng(seed).normal(0, 40, v.size)
        free = np.linalg.lstsq(x, y, rcond=None)[0]
        if free[1] < 0:
            break
    assert free[1] < 0  # a case the unconstrained fit gets wrong
    b, active = _bounded(x, y, np.zeros(3), np.full(3, np.inf))
    ref = np.linalg.lstsq(x[:, [0, 2]], y, rcond=None)[0]
    assert b[1] == 0.0 and active.tolist() == [False, True, False]
    np.testing.assert_allclose(b[[0, 2]], ref, rtol=1e-9)


def test_battery_power_score_equals_a_recomputation(tmp_path):
    """The held-out score of a BEV run: recomputed here from the written [electric_drive]
    numbers, the speed derivative and the measured power (numpy), against the job's row."""
    from hevval.core.filters import derivative
    from hevval.identify.job import identify_runs
    from hevval.metrics.fit import fit_metrics

    h = ingest.read(HWFET, mapping=BEV / "mapping.toml")
    n = ingest.read(NYCC, mapping=BEV / "mapping.toml")
    job = identify_runs("roadload", [("H", h)], tmp_path / "rl", [("N", n)], base=BASE, mass_kg=1919.0)
    d = tomllib.loads((tmp_path / "rl" / "vehicle.toml").read_text())["electric_drive"]
    v = n["vehicle.speed"]
    a = derivative(v, n.rate, 1.0)
    wheel = (1919.0 * a + d["road_load_A_N"] + d["road_load_B_N_per_mps"] * v + d["road_load_C_N_per_mps2"] * v ** 2) * v
    need = wheel + d["aux_power_W"]
    model = np.where(need > 0, need / d["drive_efficiency"], need * d["regen_efficiency"])
    measured = -n["battery.voltage"] * n["battery.current"]
    keep = v > 1.0
    ref = fit_metrics(measured[keep], model[keep])
    row = next(r for r in job.rows if r.role == "test")
    assert row.check == "battery_power" and row.n == int(keep.sum())
    assert row.r2 == pytest.approx(ref.r2, rel=1e-9) and row.rmse == pytest.approx(ref.rmse, rel=1e-9)
