"""``inspect_log`` / ``hevval inspect`` and ``hevval ingest``."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from _cangen import POWERTRAIN_DBC, RATES, random_frames, write_candump
from hevval import ingest
from hevval.cli import app
from hevval.ingest.survey import Timing, inspect_log

DATA = Path(__file__).parent / "data" / "css-canedge"
TRUCK = DATA / "j1939-truck-idle"
runner = CliRunner()


def test_timing():
    tm = Timing.of(np.array([0.0, 0.1, 0.2, 0.5]))
    assert tm.count == 4 and tm.rate == pytest.approx(3 / 0.5) and tm.max_gap == pytest.approx(0.3)
    assert tm.jitter == pytest.approx(np.std([0.1, 0.1, 0.3]))
    assert np.isnan(Timing.of(np.array([1.0])).rate)


@pytest.fixture(scope="module")
def ptlog(tmp_path_factory):
    d = tmp_path_factory.mktemp("insp")
    dbc = d / "powertrain.dbc"
    dbc.write_text(POWERTRAIN_DBC)
    t, ids, data, lengths = random_frames(30_000, seed=11)
    ids[:40] = 0x7DF  # frames with no DBC entry
    lengths[ids == 0x7DF] = 8
    log = d / "pt.log"
    write_candump(log, t, ids, data, lengths)
    return log, dbc, t, ids


def test_inspect_can_log(ptlog):
    log, dbc, t, ids = ptlog
    rep = inspect_log(log, dbc=dbc)
    assert rep.frames == 30_000 and rep.buses == ["can0"]
    assert rep.unknown_ids == {"0x7DF": 40}
    by = {m.name: m for m in rep.messages}
    assert set(by) == {"HCU_Cmd", "ECU_Status", "MCU_Status", "BMS_Pack", "BMS_Cells", "TCU_Status",
                       "Clutch_Status", "Vehicle_Dyn", "Driver_Input", "HCU_Internal"}
    span = t[-1] - t[40]
    total = sum(RATES.values())
    for fid, name in [(257, "ECU_Status"), (265, "HCU_Internal")]:
        m = by[name]
        sel = ids == fid
        assert m.timing.count == sel.sum() and m.frame_id == f"0x{fid:03X}"
        assert m.timing.rate == pytest.approx(sel.sum() / span, rel=0.05)
        assert m.timing.rate == pytest.approx(RATES[fid] / total * (30_000 / span), rel=0.1)
        assert m.timing.max_gap == pytest.approx(np.diff(t[sel]).max())
        assert m.timing.jitter == pytest.approx(np.diff(t[sel]).std(), rel=1e-6)
    # multiplexed signals: fewer samples than their message has frames
    cells = by["BMS_Cells"]
    assert cells.signals["CellVoltMin"].count < cells.timing.count == cells.signals["CellMux"].count
    assert cells.units["CellVoltMin"] == "V"
    assert rep.decode_errors == {}


def test_inspect_without_dbc_lists_ids(ptlog):
    log, _, _, ids = ptlog
    rep = inspect_log(log)
    assert {m.frame_id for m in rep.messages} == {f"0x{i:03X}" for i in np.unique(ids)}
    assert sum(m.timing.count for m in rep.messages) == 30_000


def test_inspect_cli_can_and_csv(ptlog, tmp_path):
    log, dbc, _, _ = ptlog
    res = runner.invoke(app, ["inspect", str(log), "--dbc", str(dbc)])
    assert res.exit_code == 0, res.output
    for word in ("ECU_Status", "EngSpeed", "rate [Hz]", "max gap [s]", "jitter [s]", "0x7DF", "decode errors"):
        assert word in res.output
    csv = tmp_path / "run.csv"
    csv.write_text("t,engine.speed\n" + "".join(f"{k * 0.05:.2f},{100 + k}\n" for k in range(100)))
    rep = inspect_log(csv)
    assert rep.channels["engine.speed"].count == 100
    assert rep.channels["engine.speed"].rate == pytest.approx(20)
    res = runner.invoke(app, ["inspect", str(csv)])
    assert res.exit_code == 0 and "engine.speed" in res.output


def test_inspect_real_truck_rates():
    rep = inspect_log(TRUCK / "11111111_00000012_00000001.MF4", dbc=TRUCK / "j1939_subset_handwritten.dbc")
    by = {m.name: m for m in rep.messages}
    assert by["EEC1"].timing.rate == pytest.approx(100, rel=0.02)
    assert by["LFE1"].timing.rate == pytest.approx(10, rel=0.02)
    assert by["EEC1"].frame_id == "PGN 0xF004"
    assert by["EEC1"].timing.max_gap < 0.05  # no dropouts in 127 s of 10 ms frames
    assert rep.notes["j1939_transport"]["bam_complete"] > 0
    assert rep.unknown_ids  # the DBC is a subset: the rest is listed


@pytest.mark.parametrize("suffix", [".csv", ".parquet", ".mcap"])
def test_ingest_cli_writes_native_run(tmp_path, suffix):
    if suffix == ".mcap" and importlib.util.find_spec("hevval.ingest.mcap") is None:
        pytest.skip("MCAP writer (hevval.ingest.mcap) not in this branch yet")
    out = tmp_path / f"truck{suffix}"
    res = runner.invoke(app, ["ingest", str(TRUCK / "11111111_00000012_00000001.MF4"),
                              "--mapping", str(TRUCK / "truck.toml"), "--rate", "10", "-o", str(out)])
    assert res.exit_code == 0, res.output
    run = ingest.read(out, rate=10)
    assert set(run.names) == {"engine.speed", "engine.fuel_rate", "vehicle.speed"}
    assert run.rate == pytest.approx(10)
    assert 600 * np.pi / 30 < np.median(run["engine.speed"]) < 700 * np.pi / 30
    direct = ingest.read(TRUCK / "11111111_00000012_00000001.MF4", mapping=TRUCK / "truck.toml", rate=10)
    np.testing.assert_allclose(run["engine.speed"], direct["engine.speed"], rtol=1e-12)


def test_ingest_cli_bad_output_type(tmp_path):
    res = runner.invoke(app, ["ingest", str(TRUCK / "11111111_00000012_00000001.MF4"),
                              "--mapping", str(TRUCK / "truck.toml"), "-o", str(tmp_path / "x.txt")])
    assert res.exit_code == 2
