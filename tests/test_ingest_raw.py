"""``hevval ingest LOG -o OUT --raw``: the long table t, channel, value at the
logged samples, its start time in the file, read back by hevval's readers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from typer.testing import CliRunner

from hevval import ingest
from hevval.cli import app
from hevval.ingest import mapping as mp
from hevval.ingest.raw import format_start, parse_start

EV6 = Path(__file__).parent / "data" / "css-canedge" / "kia-ev6-uds"
TRUCK = Path(__file__).parent / "data" / "css-canedge" / "j1939-truck-idle"


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
@pytest.mark.parametrize("log, mapping", [
    (EV6 / "2F6913DB_00001089_00000001-63BEF5CD.MF4", EV6 / "ev6.toml"),
    (EV6 / "2F6913DB_00001089_00000001-63BEF5CD.candump.log", EV6 / "ev6.toml"),
    (TRUCK / "11111111_00000012_00000001.MF4", TRUCK / "truck.toml"),
])
def test_ingest_raw_long_table_round_trip(tmp_path, suffix, log, mapping):
    out = tmp_path / f"raw{suffix}"
    res = CliRunner().invoke(app, ["ingest", str(log), "--mapping", str(mapping), "-o", str(out), "--raw"])
    assert res.exit_code == 0, res.output
    raw, m = ingest.read_raw(log, mapping)
    want = mp.apply(raw, m, log)  # mapped channels in SI at their logged samples
    back, _ = ingest.read_raw(out)
    assert back.start_time == raw.start_time  # exactly: the stamp is written losslessly
    assert sorted(back.signals) == sorted(want)
    for name, s in want.items():
        np.testing.assert_array_equal(back.signals[name].t, s.t)  # no resampling
        np.testing.assert_array_equal(back.signals[name].v, s.v)
    t = np.concatenate([s.t for s in back.signals.values()])
    assert t.min() >= 0  # seconds since the log's own start (MF4 header / first frame)
    if suffix == ".csv":
        lines = out.read_text().splitlines()
        assert lines[0] == "t,time_utc,channel,value"  # the header first: pandas, DuckDB, spreadsheets
        first_t, first_utc = lines[1].split(",")[:2]
        assert first_utc == format_start(raw.start_time + float(first_t)).replace("+00:00", "Z") or \
            np.datetime64(first_utc.removesuffix("Z"), "ns") == np.datetime64(format_start(raw.start_time)[:29], "ns") \
            + np.timedelta64(round(float(first_t) * 1e9), "ns")
    else:
        import pyarrow.parquet as pq

        assert pq.read_schema(out).metadata[b"hevval.start_time"] == format_start(raw.start_time).encode()


def test_candump_raw_times_start_at_the_first_frame(tmp_path):
    log = EV6 / "2F6913DB_00001089_00000001-63BEF5CD.candump.log"
    out = tmp_path / "r.csv"
    assert CliRunner().invoke(app, ["ingest", str(log), "--mapping", str(EV6 / "ev6.toml"), "-o", str(out),
                                    "--raw"]).exit_code == 0
    back, _ = ingest.read_raw(out)
    first_line = float(log.read_text().split(")", 1)[0].strip("("))
    assert back.start_time == first_line  # 1673458929.103950, the first frame
    # first DID 0x0101 response: FF at 1673458971.628150 (candump line), stamped there
    assert back.signals["battery.soc"].t[0] + back.start_time == pytest.approx(1673458971.628150, rel=0, abs=1e-6)


def test_raw_to_mcap_is_exit_2_and_writes_nothing(tmp_path):
    out = tmp_path / "r.mcap"
    res = CliRunner().invoke(app, ["ingest", str(EV6 / "2F6913DB_00001089_00000001-63BEF5CD.MF4"),
                                   "--mapping", str(EV6 / "ev6.toml"), "-o", str(out), "--raw"])
    assert res.exit_code == 2 and "--raw writes .csv or .parquet" in res.stderr and not out.exists()


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.floats(1e8, 4e9, allow_nan=False))  # 1973..2096: a float has no ns digits below its ulp there
def test_start_time_text_is_lossless(posix):
    assert parse_start(format_start(posix)) == posix
