"""Acceptance on a real log from another lab: the MOTIVES-LAB BEV's battery-only vehicle
(fitted on its HWFET run by scripts/build_motives_bev.py) validates the held-out NYCC run
with ``--checks battery_voltage --soc0 ocv``, and the reports show only that check."""

import importlib.util
import json
import re

import pytest

from conftest import ROOT
from hevval.validation.checks import CHECKS, select
from hevval.models.params import load_vehicle

BEV = ROOT / "datasets" / "realdata" / "motives_bev"
NYCC = BEV / "10_NYCC_1.csv.gz"
MAPPING = BEV / "mapping.toml"
VEHICLE = ROOT / "datasets" / "vehicles" / "motives_bev"


def _script():
    spec = importlib.util.spec_from_file_location("build_motives_bev", ROOT / "scripts" / "build_motives_bev.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_bev_battery_only_validates_on_nycc_and_the_report_shows_only_that_check(cli, tmp_path):
    veh = load_vehicle(VEHICLE)
    assert veh.battery is not None and all(getattr(veh, s) is None for s in ("engine", "motor", "clutch", "amt", "body"))
    html, js = tmp_path / "r.html", tmp_path / "r.json"
    code, out, err = cli("validate", NYCC, "--mapping", MAPPING, "--vehicle", VEHICLE, "--checks", "battery_voltage",
                         "--soc0", "ocv", "--html", html, "--json", js)
    assert code == 0, out + err
    doc = json.loads(js.read_text())
    assert [c["name"] for c in doc["checks"]] == ["battery_voltage"]
    m = doc["checks"][0]["metrics"]
    # held out from the fit, default gates (slope 0.85..1.15, R^2 >= 0.8, SDFE <= 8 V)
    assert 0.95 < m["slope"] < 1.05 and m["r2"] > 0.95 and m["sdfe"] < 0.3 and m["rmse"] < 0.4
    assert {g["check"] for g in doc["gates"]} == {"battery_voltage"} and doc["passed"] is True
    soc0 = doc["initial"][0]
    assert soc0["channel"] == "battery.soc" and 0.6 < soc0["value"] < 0.85
    text = html.read_text()
    # check sections, table rows, navigation and gate rows all address a check as #check-<name>
    assert set(re.findall(r'(?:id="|href="#)check-([a-z_]+)"', text)) == {"battery_voltage"}
    titles = [c.title for c in CHECKS if c.name != "battery_voltage"]
    assert not [t for t in titles if t in text], "another check appears in the HTML report"


def test_vehicle_directory_is_rebuilt_byte_identical(tmp_path):
    _script().main(["--out", str(tmp_path)])
    for name in ("vehicle.toml", "battery_pack.csv"):
        assert (tmp_path / name).read_bytes() == (VEHICLE / name).read_bytes(), name


def test_assumed_capacity_and_soc_anchor_do_not_change_the_check(tmp_path):
    """Capacity and absolute SOC are assumptions (not in the logs): with a linear OCV in charge
    and --soc0 ocv, the battery_voltage check is the same for any of them."""
    from hevval import ingest
    from hevval.validation.pipeline import validate

    run = ingest.read(NYCC, mapping=MAPPING)
    shipped = validate(run, load_vehicle(VEHICLE), checks=select("battery_voltage"), soc0="ocv")
    _script().main(["--out", str(tmp_path), "--capacity-ah", "60", "--soc-at-start", "0.6"])
    other = validate(run, load_vehicle(tmp_path), checks=select("battery_voltage"), soc0="ocv")
    a, b = shipped.check("battery_voltage"), other.check("battery_voltage")
    assert shipped.initial[0].value != pytest.approx(other.initial[0].value, abs=0.05)
    # equal to the 1 uV the table's OCV is written with (6 decimals)
    assert abs(a.simulation - b.simulation).max() < 1e-6


def test_fitted_resistance_is_the_pulse_resistance_of_the_log():
    """The script's least squares against an independent estimate: the median dV/dI of the
    large 1 s current steps of the HWFET log (|dI| > 20 A), within 10 %."""
    import numpy as np

    mod = _script()
    t, i, v = mod.read("07_HWYFET_1")
    f = mod.fit(t, i, v)
    di, dv = i[20:] - i[:-20], v[20:] - v[:-20]
    big = np.abs(di) > 20
    r_steps = float(np.median(dv[big] / di[big]))
    assert 0.04 < f["r_dis"] < 0.12 and 0.04 < f["r_chg"] < 0.12
    assert f["r_dis"] == pytest.approx(r_steps, rel=0.10) and f["r_chg"] == pytest.approx(r_steps, rel=0.10)
