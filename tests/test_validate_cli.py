"""``hevval validate``: exit codes, outputs, and every bad input of the issue."""

import json
import shutil

import numpy as np
import pandas as pd
import pytest

from conftest import ROOT, SAMPLE, SAMPLE_CSV


def test_validate_sample_exit_0_with_json_and_traces(cli, tmp_path):
    code, out, err = cli("validate", SAMPLE, "--json", tmp_path / "o.json", "--traces", tmp_path / "t.parquet")
    assert code == 0, err
    # 6 checks: 18 Table 3 bounds, 6 bias, 3 Table 5 totals, 6 coverage
    assert "battery_voltage" in out and "all 33 gates passed" in out
    doc = json.loads((tmp_path / "o.json").read_text())
    assert doc["passed"] is True and doc["input"]["sha256"] == __import__("hevval.core.run").core.run.file_sha256(SAMPLE)
    assert doc["hevval_version"] and doc["vehicle"]["name"] == "reference_bus"
    assert {c["name"] for c in doc["checks"]} == {"battery_voltage", "battery_current", "soc", "fuel_rate",
                                                  "amt_torque", "vehicle_speed"}
    tr = pd.read_parquet(tmp_path / "t.parquet")
    from hevval import ingest
    run = ingest.read(SAMPLE)
    assert len(tr) > 26000 and "soc.simulation" in tr and "soc.experiment" in tr
    # each check on its own window: the run its own channels make (the sample's streams start apart)
    own = run.subset(("battery.current", "battery.soc"))
    soc = tr["soc.experiment"].to_numpy()
    np.testing.assert_array_equal(soc[:len(own)], own["battery.soc"])
    assert np.isnan(soc[len(own):]).all()
    np.testing.assert_allclose(tr["soc.t"].to_numpy()[:len(own)], own.t + own.offset_in(run), rtol=0, atol=1e-9)


def test_failing_gate_exit_1(cli, tmp_path):
    g = tmp_path / "g.toml"
    g.write_text('[battery_voltage]\nrmse = { max = 0.01 }\n')
    code, out, err = cli("validate", SAMPLE, "--gates", g)
    assert code == 1 and "battery_voltage" in out and "rmse" in out


def test_skipped_check_fails_its_gates_unless_ignored(cli, tmp_path):
    df = pd.read_csv(SAMPLE_CSV, skiprows=1).drop(columns=["battery.voltage"])  # line 1: "# start_time=..."
    p = tmp_path / "run.csv"
    df.to_csv(p, index=False)
    g = tmp_path / "g.toml"
    g.write_text('[battery_voltage]\nr2 = { min = 0.5 }\n')
    code, out, _ = cli("validate", p, "--gates", g)
    assert code == 1 and "skipped" in out
    # ignored: the run passes on the gate that was evaluated (with none, nothing would be validated: exit 1)
    g.write_text('on_skipped = "ignore"\n[battery_voltage]\nr2 = { min = 0.5 }\n[soc]\nr2 = { min = 0.5 }\n')
    code, out, _ = cli("validate", p, "--gates", g, "--json", tmp_path / "o.json")
    assert code == 0
    doc = json.loads((tmp_path / "o.json").read_text())
    bv = next(c for c in doc["checks"] if c["name"] == "battery_voltage")
    assert bv["status"] == "skipped" and bv["metrics"] is None


def bad(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


CSV_HEAD = "t,battery.current,battery.voltage\n"


@pytest.mark.parametrize("name,text,msg", [
    ("empty.csv", "", "empty file"),
    ("noheader.csv", "\n\n", "empty file"),
    ("text.csv", CSV_HEAD + "0,1,300\n0.05,abc,300\n0.1,1,300\n", "column 'battery.current' is not numeric"),
    ("notime.csv", "x,battery.current\n0,1\n1,2\n", "no time column 't'"),
    ("dup.csv", CSV_HEAD + "0,1,300\n0.05,1,300\n0.05,1,300\n0.1,1,300\n", "time column 't' repeats 1 stamp(s)"),
    ("back.csv", CSV_HEAD + "0,1,300\n0.1,1,300\n0.05,1,300\n0.2,1,300\n", "time column 't' steps back at data row 3"),
    ("run.xyz", "whatever", "unknown file type"),
])
def test_bad_logs_exit_2_one_line(cli, tmp_path, name, text, msg):
    p = bad(tmp_path, name, text)
    before = sorted(tmp_path.iterdir())
    code, out, err = cli("validate", p, "--json", tmp_path / "o.json")
    assert code == 2
    line = err.strip()
    assert "\n" not in line and str(p) in line and msg in line, err
    assert "Traceback" not in err + out
    assert sorted(tmp_path.iterdir()) == before  # no partial output
    assert p.read_text() == text  # input untouched


def test_missing_file(cli, tmp_path):
    code, _, err = cli("validate", tmp_path / "nope.csv")
    assert code == 2 and "no such file" in err


def test_mapping_errors(cli, tmp_path):
    m = bad(tmp_path, "m.toml", '[channels]\n"battery.current" = { source = "I_pack", unit = "A" }\n')
    code, _, err = cli("validate", SAMPLE_CSV, "--mapping", m)
    assert code == 2 and "I_pack" in err and str(m) in err
    m = bad(tmp_path, "m2.toml", '[channels]\n"battery.current" = { source = "battery.current", unit = "SED" }\n')
    code, _, err = cli("validate", SAMPLE_CSV, "--mapping", m)
    assert code == 2 and "unknown unit 'SED'" in err and str(m) in err


def test_broken_vehicle_map(cli, tmp_path):
    veh = tmp_path / "veh"
    shutil.copytree(ROOT / "datasets" / "vehicles" / "reference_bus", veh)
    fl = veh / "engine_full_load.csv"
    rows = fl.read_text().splitlines()
    rows[2], rows[3] = rows[3], rows[2]  # speed axis no longer increasing
    fl.write_text("\n".join(rows) + "\n")
    code, _, err = cli("validate", SAMPLE_CSV, "--vehicle", veh)
    assert code == 2 and "engine_full_load.csv" in err and "not strictly increasing" in err


@pytest.mark.parametrize("edit,msg", [
    (lambda d: (d / "battery_pack.csv").write_text("soc,ocv_V\n0,300\n1,360\n"), "missing column 'r_discharge_ohm'"),
    (lambda d: (d / "motor_electric_power.csv").unlink(), "map file not found"),
    (lambda d: (d / "vehicle.toml").write_text((d / "vehicle.toml").read_text().replace(
        "efficiencies = [0.96, 0.965, 0.97, 0.975, 0.985, 0.975]", "efficiencies = [0.96, 0.965]")), "6 ratios but 2 efficiencies"),
    (lambda d: (d / "vehicle.toml").write_text((d / "vehicle.toml").read_text().replace(
        "mass_kg = 15230.0", "mass_kg = -1")), "'mass_kg' must be positive"),
])
def test_vehicle_directory_checks(tmp_path, edit, msg):
    from hevval.core.errors import HevvalInputError
    from hevval.models.params import load_vehicle

    veh = tmp_path / "veh"
    shutil.copytree(ROOT / "datasets" / "vehicles" / "reference_bus", veh)
    edit(veh)
    with pytest.raises(HevvalInputError, match=msg):
        load_vehicle(veh)


def test_bad_gate_file(cli, tmp_path):
    g = bad(tmp_path, "g.toml", "[battery_voltage]\nr3 = { min = 1 }\n")
    code, _, err = cli("validate", SAMPLE_CSV, "--gates", g)
    assert code == 2 and "unknown metric 'r3'" in err
    g = bad(tmp_path, "g2.toml", "[battery_voltag]\nr2 = { min = 1 }\n")
    code, _, err = cli("validate", SAMPLE_CSV, "--gates", g)
    assert code == 2 and "unknown check [battery_voltag]" in err


def test_bad_traces_suffix_writes_nothing(cli, tmp_path):
    code, _, err = cli("validate", SAMPLE_CSV, "--json", tmp_path / "o.json", "--traces", tmp_path / "t.xlsx")
    assert code == 2 and ".csv, .parquet or .mcap" in err
    assert list(tmp_path.iterdir()) == []



def test_csv_and_every_mcap_variant_give_identical_json_metrics(cli, tmp_path):
    """One run as CSV and as MCAP (chunked zstd, chunked lz4, unchunked, no summary): same metrics, bit for bit."""
    from hevval import ingest
    from hevval.ingest import delimited as csv_io
    from hevval.ingest import mcap as mcap_io

    run = ingest.read(SAMPLE).window(0, 300)
    csv_io.write(run, tmp_path / "r.csv")
    variants = {"zstd": dict(compression="zstd"), "lz4": dict(compression="lz4"),
                "unchunked": dict(chunked=False), "nosummary": dict(summary=False)}
    for name, kw in variants.items():
        mcap_io.write(run, tmp_path / f"{name}.mcap", **kw)
    docs = {}
    for name in ["r.csv"] + [f"{v}.mcap" for v in variants]:
        code, _, err = cli("validate", tmp_path / name, "--json", tmp_path / f"{name}.json", "-q")
        assert code in (0, 1), err
        doc = json.loads((tmp_path / f"{name}.json").read_text())
        docs[name] = [c["metrics"] for c in doc["checks"]]
    for name, metrics in docs.items():
        assert metrics == docs["r.csv"], name
