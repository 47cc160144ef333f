"""Mappings and time, second round (issue 20, items 5-7): the lab clock's time zone for
naive stamps, repeated stamps with a stated policy, and a missing column's hint that lists
the file's columns, the one meant first.  References: ``zoneinfo``/``datetime`` for the
zones, numpy by hand for the policies."""

from __future__ import annotations

import datetime as dt
import gzip
import zoneinfo

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from conftest import ROOT
from hevval import ingest
from hevval.cli import app
from hevval.core.errors import HevvalInputError
from hevval.ingest.survey import inspect_log

BEV = ROOT / "datasets" / "realdata" / "motives_bev"
NYCC = BEV / "10_NYCC_1.csv.gz"
HWFET = BEV / "07_HWYFET_1.csv.gz"


def _csv(tmp_path, stamps, values, name="wall.csv"):
    p = tmp_path / name
    pd.DataFrame({"Time": stamps, "V": values}).to_csv(p, index=False)
    return p


def _map(tmp_path, time: str, extra: str = "", name="m.toml"):
    m = tmp_path / name
    m.write_text(f"[time]\n{time}\n[channels]\n\"battery.voltage\" = {{ source = \"V\" }}\n{extra}")
    return m


# ----------------------------------------------------------------------------- item 5: the lab clock's zone
@pytest.mark.parametrize("zone, local", [
    ("Europe/Berlin", "2022-11-16 13:44:44.441"),  # CET, UTC+1
    ("Europe/Berlin", "2022-07-16 13:44:44.441"),  # CEST, UTC+2
    ("America/New_York", "2022-11-16 13:44:44.441"),
    ("Asia/Kolkata", "2022-11-16 13:44:44.441"),  # a half-hour offset
    ("UTC", "2022-11-16 13:44:44.441"),
])
def test_naive_stamps_are_read_in_the_named_zone(tmp_path, zone, local):
    first = dt.datetime.fromisoformat(local)
    stamps = [(first + dt.timedelta(seconds=0.05 * k)).isoformat(sep=" ", timespec="milliseconds") for k in range(200)]
    p = _csv(tmp_path, stamps, np.linspace(380, 390, 200))
    run = ingest.read(p, mapping=_map(tmp_path, f'source = "Time"\nunit = "datetime"\ntimezone = "{zone}"'))
    expect = first.replace(tzinfo=zoneinfo.ZoneInfo(zone)).timestamp()
    assert run.meta.start_time == pytest.approx(expect, abs=1e-6)
    utc = ingest.read(p, mapping=_map(tmp_path, 'source = "Time"\nunit = "datetime"', name="u.toml"))
    offset = first.replace(tzinfo=zoneinfo.ZoneInfo(zone)).utcoffset().total_seconds()
    assert utc.meta.start_time - run.meta.start_time == pytest.approx(offset, abs=1e-6)  # before: always UTC
    assert run.duration == pytest.approx(199 * 0.05, abs=1e-9)


def test_the_hour_the_clocks_go_back_is_placed_in_order_and_a_skipped_one_refused(tmp_path):
    zone = zoneinfo.ZoneInfo("Europe/Berlin")
    # 2022-10-30: 03:00 CEST -> 02:00 CET; a logger at 1 sample / 10 min writes 02:xx twice
    utc0 = dt.datetime(2022, 10, 29, 23, 30, tzinfo=dt.timezone.utc)
    utc = [utc0 + dt.timedelta(minutes=10 * k) for k in range(12)]
    local = [u.astimezone(zone).replace(tzinfo=None).isoformat(sep=" ") for u in utc]
    assert len(set(local)) < len(local)  # the wall clock repeats itself
    p = _csv(tmp_path, local, np.arange(12.0))
    m = _map(tmp_path, 'source = "Time"\nunit = "datetime"\ntimezone = "Europe/Berlin"')
    raw, _ = ingest.read_raw(p, mapping=m)
    np.testing.assert_allclose(raw.signals["V"].t + raw.start_time, [u.timestamp() for u in utc], rtol=0, atol=1e-6)
    # 2022-03-27 02:30 does not exist in Berlin (the clocks jump from 02:00 to 03:00)
    p = _csv(tmp_path, ["2022-03-27 01:50:00", "2022-03-27 02:30:00", "2022-03-27 03:10:00"], [1.0, 2, 3], "gap.csv")
    with pytest.raises(HevvalInputError, match=r"time column 'Time': the stamp 2022-03-27 02:30:00 at data row 2 "
                                               r"does not exist in Europe/Berlin"):
        ingest.read_raw(p, mapping=m)


def test_stamps_with_their_own_offset_keep_it(tmp_path):
    stamps = ["2022-11-16T13:44:44.441+05:00", "2022-11-16T13:44:45.441+05:00", "2022-11-16T13:44:46.441+05:00"]
    p = _csv(tmp_path, stamps, [1.0, 2, 3])
    raw, _ = ingest.read_raw(p, mapping=_map(tmp_path, 'source = "Time"\nunit = "datetime"\ntimezone = "Europe/Berlin"'))
    assert raw.start_time == pytest.approx(dt.datetime.fromisoformat(stamps[0]).timestamp(), abs=1e-6)


def test_naive_parquet_timestamps_are_read_in_the_named_zone(tmp_path):
    first = dt.datetime(2022, 11, 16, 13, 44, 44, 441000)
    ts = pa.array([first + dt.timedelta(seconds=k) for k in range(30)], pa.timestamp("ms"))
    p = tmp_path / "w.parquet"
    pq.write_table(pa.table({"Time": ts, "V": np.linspace(380, 390, 30)}), p)
    m = _map(tmp_path, 'source = "Time"\nunit = "datetime"\ntimezone = "Asia/Tokyo"')
    raw, _ = ingest.read_raw(p, mapping=m)
    assert raw.start_time == pytest.approx(first.replace(tzinfo=zoneinfo.ZoneInfo("Asia/Tokyo")).timestamp(), abs=1e-6)


@pytest.mark.parametrize("time, expect", [
    ('source = "Time"\nunit = "datetime"\ntimezone = "Europe/Berln"', "did you mean 'Europe/Berlin'?"),
    ('source = "Time"\nunit = "ms"\ntimezone = "Europe/Berlin"', "timezone applies to date-time stamps"),
    ('source = "Time"\nunit = "datetime"\ntimezone = 1', "expected an IANA zone name"),
])
def test_a_bad_timezone_is_exit_2(tmp_path, time, expect):
    with pytest.raises(HevvalInputError, match="m.toml") as e:
        ingest.read(NYCC, mapping=_map(tmp_path, time))
    assert expect in str(e.value)


# ----------------------------------------------------------------------------- item 6: repeated stamps
def _repeating(tmp_path):
    t = np.array([0.0, 0.05, 0.10, 0.10, 0.15, 0.20, 0.20, 0.20, 0.25, 0.30])
    v = np.array([1.0, 2.0, 3.0, 5.0, 6.0, 7.0, np.nan, 9.0, 10.0, 11.0])
    p = tmp_path / "rep.csv"
    pd.DataFrame({"PhaseTime": t, "V": v}).to_csv(p, index=False)
    return p, t, v


def test_repeated_stamps_are_refused_naming_column_count_rows_and_remedy(tmp_path):
    p, _, _ = _repeating(tmp_path)
    m = _map(tmp_path, 'source = "PhaseTime"')
    with pytest.raises(HevvalInputError) as e:
        ingest.read(p, mapping=m)
    assert ("time column 'PhaseTime' repeats 3 stamp(s) (data rows 4, 7, 8 repeat the row before)" in e.value.what
            and '[time] duplicates = "first", "last" or "mean"' in e.value.what)
    res = CliRunner().invoke(app, ["validate", str(p), "--mapping", str(m)])
    assert res.exit_code == 2 and "repeats 3 stamp(s)" in res.stderr


@pytest.mark.parametrize("policy, expect", [
    ("first", [1.0, 2.0, 3.0, 6.0, 7.0, 10.0, 11.0]),
    ("last", [1.0, 2.0, 5.0, 6.0, 9.0, 10.0, 11.0]),
    ("mean", [1.0, 2.0, 4.0, 6.0, 8.0, 10.0, 11.0]),  # the NaN cell is a gap, not a value
])
def test_each_duplicates_policy(tmp_path, policy, expect):
    p, t, _ = _repeating(tmp_path)
    raw, _ = ingest.read_raw(p, mapping=_map(tmp_path, f'source = "PhaseTime"\nduplicates = "{policy}"'))
    s = raw.signals["V"]
    np.testing.assert_array_equal(s.t, np.unique(t))
    np.testing.assert_array_equal(s.v, expect)
    assert raw.extra["time_repeats"] == {"column": "PhaseTime", "rows": 3, "policy": policy}


def test_a_time_column_stepping_back_is_named(tmp_path):
    p = tmp_path / "back.csv"
    p.write_text("t,battery.voltage\n0,1\n1,2\n0.5,3\n2,4\n")
    with pytest.raises(HevvalInputError, match=r"time column 't' steps back at data row 3 \(1 s -> 0.5 s"):
        ingest.read(p)


@pytest.mark.parametrize("log, repeats", [(NYCC, 8), (HWFET, 7)])
def test_real_dyno_phase_time_repeats_are_reported_by_inspect(tmp_path, log, repeats):
    """The dyno's PhaseTime repeats its last stamps (datasets/README.md): inspect counts them and
    gives the rate of the distinct stamps, 20 Hz, where it gave 20.01 Hz counting repeats as samples."""
    m = tmp_path / "pt.toml"
    m.write_text('[time]\nsource = "PhaseTime"\n[channels]\n"vehicle.speed" = { source = "DAActualSpeed", unit = "km/h" }\n')
    rep = inspect_log(log, mapping=m)
    st = rep.channels["DAActualSpeed"]
    with gzip.open(log, "rt") as f:
        phase = pd.read_csv(f)["PhaseTime"].to_numpy()
    distinct = np.unique(phase)
    assert st.repeated == repeats == phase.size - distinct.size
    assert st.rate == pytest.approx((distinct.size - 1) / (distinct[-1] - distinct[0]), rel=1e-12)
    assert "repeats %d stamp(s)" % repeats in rep.notes["repeated_stamps"]
    res = CliRunner().invoke(app, ["inspect", str(log), "--mapping", str(m)])
    assert res.exit_code == 0 and "repeated stamps" in res.stdout
    with pytest.raises(HevvalInputError, match=f"repeats {repeats} stamp"):
        ingest.read(log, mapping=m)
    m.write_text(m.read_text().replace('source = "PhaseTime"', 'source = "PhaseTime"\nduplicates = "last"'))
    run = ingest.read(log, mapping=m)
    assert abs(run.duration - (distinct[-1] - distinct[0])) < 0.05  # on the 20 Hz grid


# ----------------------------------------------------------------------------- item 7: the missing column's hint
def test_a_missing_column_hint_lists_the_file_columns_the_one_meant_first(tmp_path):
    m = tmp_path / "m.toml"
    m.write_text('[time]\nsource = "Time"\nunit = "datetime"\n[channels]\n'
                 '"battery.voltage" = { source = "REESS_Voltage", unit = "V" }\n')
    with pytest.raises(HevvalInputError) as e:
        ingest.read(NYCC, mapping=m)
    have = e.value.what.split("(it has: ")[1].rstrip(")").split(", ")
    assert have[0] == "REESSVoltage"  # the one meant, first; before: "(it has: )", an empty list
    assert set(have) == {"PhaseTime", "DAScheduleSpeed", "DAActualSpeed", "REESSCurrent", "REESSCurrent2",
                         "REESSVoltage", "REESSVoltage2"}
    m.write_text('[time]\nsource = "time"\nunit = "datetime"\n[channels]\n'
                 '"battery.voltage" = { source = "REESSVoltage", unit = "V" }\n')
    with pytest.raises(HevvalInputError, match=r"no time column 'time' \(columns: Time, "):
        ingest.read(NYCC, mapping=m)
