"""hevval's CSV read as it is by the tools people use (issue 20, item 8).

Before, every hevval CSV began with a line ``# start_time=...``, which
``pandas.read_csv(path)`` with default arguments, DuckDB and spreadsheets read as the
header.  Now the first line is the header and each row carries its absolute time in
``time_utc`` (ISO 8601 UTC, nine fraction digits); hevval reads its start time back
exactly from it.  References: pandas' and DuckDB's own readers, Python's ``csv`` module
reading rows the way a spreadsheet import does."""

from __future__ import annotations

import csv

import numpy as np
import pandas as pd
import pytest

from hevval import ingest
from hevval.core.run import Run, RunMeta, Signal
from hevval.ingest.raw import write_long
from hevval.report import traces

START = 1673458929.063  # a candump stamp: the float is 1673458929.0629999637...


def _run(start=START):
    t = np.arange(0, 30, 0.05)
    return Run.from_arrays(t, {"battery.voltage": 380 + np.sin(t), "battery.current": np.cos(t)},
                           meta=RunMeta(start_time=start))


def _outputs(tmp_path):
    run = _run()
    native = tmp_path / "run.csv"
    ingest.write(run, native)
    long = tmp_path / "raw.csv"
    write_long({"battery.voltage": Signal(run.t, run["battery.voltage"])}, START, long)
    return run, native, long


def test_pandas_defaults_read_hevval_csv_as_it_is(tmp_path):
    run, native, long = _outputs(tmp_path)
    df = pd.read_csv(native)  # default arguments
    assert list(df.columns) == ["t", "time_utc", "battery.current", "battery.voltage"]
    assert df["battery.voltage"].dtype == float and len(df) == len(run)
    np.testing.assert_array_equal(df["battery.voltage"].to_numpy(), run["battery.voltage"])
    stamps = pd.to_datetime(df["time_utc"])  # an ISO column pandas parses as it is
    want = np.datetime64("2023-01-11T17:42:09.063", "ns") + np.round(run.t * 1e9).astype("timedelta64[ns]")
    np.testing.assert_array_equal(stamps.dt.tz_localize(None).to_numpy(), want)
    assert list(pd.read_csv(long).columns) == ["t", "time_utc", "channel", "value"]


def test_a_spreadsheet_import_sees_one_header_and_rectangular_rows(tmp_path):
    run, native, long = _outputs(tmp_path)
    for path in (native, long):
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        assert rows[0][0] == "t" and not rows[0][0].startswith("#")
        assert {len(r) for r in rows} == {len(rows[0])}
        float(rows[1][0])  # the first data row is data


def test_duckdb_reads_hevval_csv_as_it_is(tmp_path):
    duckdb = pytest.importorskip("duckdb")
    run, native, _ = _outputs(tmp_path)
    con = duckdb.connect()
    rel = con.execute(f"SELECT * FROM read_csv_auto('{native}')")
    names = [d[0] for d in rel.description]
    rows = rel.fetchall()
    assert names == ["t", "time_utc", "battery.current", "battery.voltage"] and len(rows) == len(run)
    np.testing.assert_array_equal([r[3] for r in rows], run["battery.voltage"])


@pytest.mark.parametrize("start", [START, 1.6e9, 1700000000.0001234, 1234567890.123456])
def test_hevval_reads_its_start_time_back_exactly(tmp_path, start):
    run = _run(start)
    p = tmp_path / "r.csv"
    ingest.write(run, p)
    back = ingest.read(p)
    assert back.meta.start_time == start  # exactly, not to a microsecond
    for n in run.names:
        np.testing.assert_array_equal(back[n], run[n])
    long = tmp_path / "l.csv"
    write_long({"battery.voltage": Signal(run.t[3:], run["battery.voltage"][3:])}, start, long)
    raw, _ = ingest.read_raw(long)
    assert raw.start_time == start  # from the first row, whose t is 0.15 s, not 0


def test_the_old_comment_line_is_still_read(tmp_path):
    p = tmp_path / "old.csv"
    p.write_text(f"# start_time={START!r} (2023-01-11T17:42:09.063000+00:00)\nt,battery.voltage\n0,1\n0.05,2\n")
    assert ingest.read(p).meta.start_time == START


def test_validation_traces_csv_is_read_by_pandas(tmp_path):
    from conftest import ROOT
    from hevval.validation.pipeline import validate_file

    bev = ROOT / "datasets" / "realdata" / "motives_bev"
    res = validate_file(bev / "10_NYCC_1.csv.gz", mapping=bev / "mapping.toml",
                        vehicle_dir=ROOT / "datasets" / "vehicles" / "motives_bev", checks=["battery_voltage"],
                        soc0="ocv")
    p = tmp_path / "tr.csv"
    traces.write(res, p)
    df = pd.read_csv(p)
    assert list(df.columns)[:2] == ["t", "time_utc"] and "battery_voltage.experiment" in df
    assert pd.to_datetime(df["time_utc"]).iloc[0] == pd.Timestamp("2022-11-16T13:44:44.441Z")
