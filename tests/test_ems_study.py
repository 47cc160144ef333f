"""The energy-management study on one short cycle (ECE-15, 195 s) through ``hevval ems compare``:
the JSON layout of issue 13, charge sustenance of every strategy, and the ordering
DP < T-ECMS <= WL-ECMS < rule of the charge-sustaining fuel.  The full study over five
cycles is ``benchmarks/bench_ems_study.py``."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from hevval.cli import app
from hevval.sim.simulate import SOC_TOLERANCE

KEYS = ("dp", "t_ecms", "wl_ecms", "rule")


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    d = tmp_path_factory.mktemp("ems")
    out, page = d / "t4.json", d / "t4.html"
    res = CliRunner().invoke(app, ["ems", "compare", "--cycles", "ece15", "--json", str(out), "--html", str(page)])
    assert res.exit_code == 0, res.output
    return json.loads(out.read_text()), page, res.output


def test_layout(study):
    doc, page, text = study
    assert set(doc) >= {"cycles", "average"}
    (c,) = doc["cycles"]
    assert c["cycle"] == "ece15"
    assert set(c["strategies"]) == set(KEYS)
    assert c["dp_grid"] == {"soc_points": 301, "gears": 6, "splits": 41}
    assert c["dp_time_s"] > 0
    for k in KEYS:
        for field in ("fuel_l_per_100km", "delta_soc", "time_per_step_s", "mu"):
            assert field in c["strategies"][k] and field in doc["average"][k]
    for k in KEYS[1:]:
        assert c["strategies"][k]["time_per_step_s"] > 0 and 1.0 <= c["strategies"][k]["mu"] <= 5.0
    assert "T-ECMS" in text and "WL-ECMS" in text
    html = page.read_text()
    assert html.count("Plotly.newPlot") >= 6 and "Fig. 7" in html and "Fig. 9" in html


def test_charge_sustaining(study):
    doc = study[0]
    s = doc["cycles"][0]["strategies"]
    for k in KEYS[1:]:  # the middle-point search's tolerance
        assert abs(s[k]["delta_soc"]) <= SOC_TOLERANCE, k
    assert abs(s["dp"]["delta_soc"]) <= 5e-4 + 1e-9  # the DP's final band


def test_ordering(study):
    s = study[0]["cycles"][0]["strategies"]
    f = {k: s[k]["fuel_l_per_100km"] for k in KEYS}
    assert f["dp"] < f["t_ecms"] <= f["wl_ecms"] < f["rule"], f


def test_bad_cycle_is_exit_2():
    res = CliRunner().invoke(app, ["ems", "compare", "--cycles", "ece15,nosuch"])
    assert res.exit_code == 2
    res = CliRunner().invoke(app, ["ems", "dp", "--cycle", "ece15", "--json", "x.txt"])
    assert res.exit_code == 2


def test_dp_cli_json_and_trajectory(tmp_path):
    import pyarrow.parquet as pq

    js, pa = tmp_path / "dp.json", tmp_path / "dp.parquet"
    res = CliRunner().invoke(app, ["ems", "dp", "--cycle", "ece15", "--soc-points", "101", "--json", str(js),
                                   "-o", str(pa)])
    assert res.exit_code == 0, res.output
    doc = json.loads(js.read_text())
    assert doc["dp_grid"] == {"soc_points": 101, "gears": 6, "splits": 41}
    t = pq.read_table(pa).to_pydict()
    assert len(t["soc"]) == 195 and abs(t["soc_next"][-1] - 0.6) <= 5e-4 + 1e-9
