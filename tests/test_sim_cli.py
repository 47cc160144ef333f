"""The simulate / cycles / ecms-tables commands, good and bad input (exit 2, one line, nothing written)."""

import shutil

import numpy as np
import pytest
from typer.testing import CliRunner

from hevval.core.channels import CHANNELS
from hevval.cli import app
from hevval.models import default_vehicle_dir

runner = CliRunner()


def _one_line_error(res):
    assert res.exit_code == 2, res.output
    lines = [x for x in res.output.strip().splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), res.output
    return lines[0]


def test_cycles_lists_every_shipped_cycle():
    res = runner.invoke(app, ["cycles"])
    assert res.exit_code == 0, res.output
    for name in ("ctcbc", "ece15", "manhattan", "wvu_interstate", "hwfet"):
        assert name in res.output
    assert "5.898" in res.output and "16.507" in res.output


def test_simulate_writes_every_channel(tmp_path):
    out = tmp_path / "sim.csv"
    res = runner.invoke(app, ["simulate", "--cycle", "ece15", "--mu", "2.6", "--rate", "10", "-o", str(out), "--summary"])
    assert res.exit_code == 0, res.output
    assert "L/100 km" in res.output and "SOC" in res.output and "gear shifts" in res.output
    from hevval.ingest import read

    run = read(out, rate=10)
    assert run.missing(CHANNELS) == []
    assert run.duration == pytest.approx(195.0, abs=0.2)
    assert np.max(run["vehicle.speed"]) * 3.6 == pytest.approx(50.0, abs=3.0)


def test_simulate_user_cycle(tmp_path):
    cyc = tmp_path / "short.csv"
    cyc.write_text("time_s,speed_kmh\n0,0\n5,0\n15,20\n25,20\n35,0\n40,0\n")
    out = tmp_path / "o.csv"
    res = runner.invoke(app, ["simulate", "--cycle", str(cyc), "--rate", "10", "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert out.exists()


def _bad_vehicle(tmp_path, **changes):
    d = tmp_path / "veh"
    shutil.copytree(default_vehicle_dir(), d)
    text = (d / "vehicle.toml").read_text()
    for old, new in changes.items():
        assert old in text
        text = text.replace(old, new)
    (d / "vehicle.toml").write_text(text)
    return d


@pytest.mark.parametrize("content, what", [
    ("time_s,speed_kmh\n0,0\n1,-3\n2,0\n", "negative speed"),
    ("time_s,speed_kmh\n0,0\n1,fast\n2,0\n", "non-numeric"),
])
def test_bad_cycle_csv(tmp_path, content, what):
    cyc = tmp_path / "bad.csv"
    cyc.write_text(content)
    out = tmp_path / "o.csv"
    line = _one_line_error(runner.invoke(app, ["simulate", "--cycle", str(cyc), "-o", str(out)]))
    assert what in line
    assert not out.exists() and list(tmp_path.iterdir()) == [cyc]


def test_unknown_cycle(tmp_path):
    out = tmp_path / "o.csv"
    line = _one_line_error(runner.invoke(app, ["simulate", "--cycle", "nosuch", "-o", str(out)]))
    assert "unknown cycle" in line
    assert not out.exists()


def test_unstable_step(tmp_path):
    out = tmp_path / "o.csv"
    line = _one_line_error(runner.invoke(app, ["simulate", "--cycle", "ece15", "--dt", "0.05", "-o", str(out)]))
    assert "unstable" in line and "dt" in line
    assert not out.exists()


def test_step_unstable_for_a_faster_clutch_actuator(tmp_path):
    d = _bad_vehicle(tmp_path, **{"actuator_time_constant_s = 0.05": "actuator_time_constant_s = 0.01"})
    out = tmp_path / "o.csv"
    line = _one_line_error(runner.invoke(app, ["simulate", "--cycle", "ece15", "--vehicle", str(d), "-o", str(out)]))
    assert "actuator 0.01 s" in line
    assert not out.exists()


def test_vehicle_that_cannot_follow(tmp_path):
    d = _bad_vehicle(tmp_path, **{"mass_kg = 15230.0": "mass_kg = 90000.0"})
    out = tmp_path / "o.csv"
    line = _one_line_error(runner.invoke(app, ["simulate", "--cycle", "hwfet", "--vehicle", str(d), "-o", str(out)]))
    assert "cannot follow" in line and "at t =" in line and "km/h behind" in line
    assert not out.exists()


@pytest.mark.parametrize("args, what", [
    (["--mu", "cheap"], "--mu"),
    (["--soc0", "0.95"], "--soc0"),
    (["--rate", "33"], "--rate"),
])
def test_bad_options(tmp_path, args, what):
    out = tmp_path / "o.csv"
    line = _one_line_error(runner.invoke(app, ["simulate", "--cycle", "ece15", *args, "-o", str(out)]))
    assert what in line
    assert not out.exists()


def test_unknown_output_type(tmp_path):
    out = tmp_path / "o.xyz"
    line = _one_line_error(runner.invoke(app, ["simulate", "--cycle", "ece15", "-o", str(out)]))
    assert "unknown output type" in line
    assert not out.exists()


def test_ecms_tables_regenerates_the_stored_file(tmp_path):
    d = tmp_path / "veh"
    shutil.copytree(default_vehicle_dir(), d)
    stored = (d / "ecms_tables.csv").read_text()
    (d / "ecms_tables.csv").unlink()
    line = _one_line_error(runner.invoke(app, ["simulate", "--cycle", "ece15", "--vehicle", str(d), "-o", str(tmp_path / "o.csv")]))
    assert "ecms-tables" in line
    res = runner.invoke(app, ["ecms-tables", "--vehicle", str(d)])
    assert res.exit_code == 0, res.output
    assert (d / "ecms_tables.csv").read_text() == stored


@pytest.mark.parametrize("old, new, what", [
    ("upshift_clutch_open = true", "upshift_clutch_open = 1", "true or false"),
    ("mu_kp = 3.0", "mu_kp = -1.0", "mu_kp"),
    ("upshift_rpm = [950.0, 1200.0, 1900.0]", "upshift_rpm = [600.0, 700.0, 800.0]", "[shift]"),
])
def test_bad_simulator_sections(tmp_path, old, new, what):
    d = _bad_vehicle(tmp_path, **{old: new})
    out = tmp_path / "o.csv"
    line = _one_line_error(runner.invoke(app, ["simulate", "--cycle", "ece15", "--vehicle", str(d), "-o", str(out)]))
    assert what in line
    assert not out.exists()


def test_stale_ecms_tables_are_refused(tmp_path):
    d = tmp_path / "veh"
    shutil.copytree(default_vehicle_dir(), d)
    fm = (d / "engine_fuel_map.csv").read_text().splitlines()
    # a 10 % thirstier engine: new Willans lines, so the stored split no longer fits
    head, rows = fm[0], fm[1:]
    out_rows = []
    for r in rows:
        n, tq, f = r.split(",")
        out_rows.append(f"{n},{tq},{float(f) * 1.1:.6g}")
    (d / "engine_fuel_map.csv").write_text("\n".join([head, *out_rows]) + "\n")
    out = tmp_path / "o.csv"
    line = _one_line_error(runner.invoke(app, ["simulate", "--cycle", "ece15", "--vehicle", str(d), "-o", str(out)]))
    assert "ecms-tables" in line and not out.exists()
    assert runner.invoke(app, ["ecms-tables", "--vehicle", str(d)]).exit_code == 0
    res = runner.invoke(app, ["simulate", "--cycle", "ece15", "--vehicle", str(d), "--rate", "1", "-o", str(out)])
    assert res.exit_code == 0, res.output
