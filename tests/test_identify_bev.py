"""Battery identification on a real BEV chassis-dyno pair (datasets/realdata/motives_bev):
train on HWFET, test on NYCC, and the reverse.  No SOC channel: charge throughput with
an assumed 150 Ah (``--capacity-ah``; the capacity is not published -- 150 Ah is what
datasets/vehicles/motives_bev assumes), test runs started by ``--soc0 ocv``.

The figures asserted are the measured ones (issue 11: "the CI test asserts what you measure")."""

from __future__ import annotations

import json

import pytest

from conftest import ROOT

BEV = ROOT / "datasets" / "realdata" / "motives_bev"
HWFET, NYCC, MAPPING = BEV / "07_HWYFET_1.csv.gz", BEV / "10_NYCC_1.csv.gz", BEV / "mapping.toml"


def _job(tmp_path_factory, model, train, test):
    from hevval.identify.job import identify_files

    out = tmp_path_factory.mktemp(f"{model}-{train.name[:2]}") / "veh"
    job = identify_files("battery", [train], out, [test], mapping=MAPPING, model=model, capacity_ah=150.0)
    return {r.role: r for r in job.rows}, job


@pytest.fixture(scope="module")
def hwfet_rc1(tmp_path_factory):
    return _job(tmp_path_factory, "rc1", HWFET, NYCC)


def test_bev_rc1_against_rint_on_the_training_run(hwfet_rc1, tmp_path_factory):
    rint, _ = _job(tmp_path_factory, "rint", HWFET, NYCC)
    rc1, _ = hwfet_rc1
    # the "R-int stops at about 0.96 where one RC branch reaches about 0.995"
    assert rint["train"].r2 == pytest.approx(0.9655, abs=0.005)  # measured 0.9655
    assert rc1["train"].r2 > 0.998


def test_bev_held_out_hwfet_to_nycc(hwfet_rc1, tmp_path_factory):
    rc1, job = hwfet_rc1
    assert any("only the OCV per ampere-hour" in n for n in job.identified.notes)
    # measured: rc1 R^2 0.99004, RMSE 0.166 V: the RMSE beats the 0.6 V with room, the R^2
    # sits on its 0.99 (0.9892 with 60 Ah: the knot spacing in Ah moves it); rc2 0.9939 / 0.124 V
    assert rc1["test"].r2 == pytest.approx(0.990, abs=0.002)
    assert rc1["test"].rmse == pytest.approx(0.166, abs=0.02)
    rc2, _ = _job(tmp_path_factory, "rc2", HWFET, NYCC)
    assert rc2["test"].r2 >= 0.99 and rc2["test"].rmse <= 0.6


def test_bev_held_out_nycc_to_hwfet_misses(tmp_path_factory):
    """NYCC moves under 1 Ah at low power: its OCV-per-Ah line does not carry to HWFET's range."""
    rc1, _ = _job(tmp_path_factory, "rc1", NYCC, HWFET)
    assert rc1["train"].r2 > 0.995
    assert rc1["test"].r2 == pytest.approx(0.917, abs=0.01)  # measured 0.9174
    assert rc1["test"].rmse == pytest.approx(1.16, abs=0.1)  # measured 1.157 V


def test_bev_partial_directory_validates_like_the_test_table(hwfet_rc1, cli, tmp_path):
    rows, job = hwfet_rc1
    code, _, err = cli("validate", NYCC, "-m", MAPPING, "--vehicle", job.out, "--checks", "battery_voltage",
                       "--soc0", "ocv", "-q", "--json", tmp_path / "v.json")
    assert code in (0, 1), err
    m = next(c for c in json.loads((tmp_path / "v.json").read_text())["checks"]
             if c["name"] == "battery_voltage")["metrics"]
    assert rows["test"].r2 == pytest.approx(m["r2"], rel=1e-12)
    assert rows["test"].rmse == pytest.approx(m["rmse"], rel=1e-12)


def test_bev_test_run_outside_the_table_is_reported_not_fitted(tmp_path):
    """With 30 Ah the table's SOC 0..1 spans 30 Ah around HWFET's start; NYCC's first voltage lies
    below it, so its row is skipped with the reason (no number from an extrapolation beyond it)."""
    from hevval.identify.job import identify_files, text_lines

    job = identify_files("battery", [HWFET], tmp_path / "veh", [NYCC], mapping=MAPPING, model="rc1",
                         capacity_ah=30.0)
    test = next(r for r in job.rows if r.role == "test")
    assert test.status == "skipped" and "outside the battery table" in test.reason
    assert any("skipped" in line and "10_NYCC_1" in line for line in text_lines(job))
