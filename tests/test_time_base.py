"""Wall-clock time (issue 9, items 5 and 6): date-time columns read as integer
nanoseconds at every resolution, and ``Run.meta.start_time`` is the absolute
time of the run's t = 0 in every file hevval reads and writes."""

import datetime as dt
import gzip
import json

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from conftest import ROOT
from hevval import ingest
from hevval.ingest.timebase import arrow_time_ns, datetime_ns
from hevval.core.run import Run, RunMeta, Signal

BEV = ROOT / "datasets" / "realdata" / "motives_bev"
BEV_MAPPING = BEV / "mapping.toml"
T0 = dt.datetime(2022, 11, 16, 13, 44, 44, 441000, tzinfo=dt.timezone.utc)  # NYCC's first stamp
UNITS = ("s", "ms", "us", "ns")


# -- 5: date-time columns ----------------------------------------------------------------

@pytest.mark.parametrize("name", ["10_NYCC_1", "07_HWYFET_1"])
def test_wall_clock_csv_has_the_span_of_its_rows(name):
    """The BEV dyno CSV, one row every 50 ms by its Time column: the span between first and
    last stamp is (rows - 1) x 0.05 s (the issue's "row count x 0.05 s" counts one interval
    too many: n rows hold n - 1 intervals)."""
    with gzip.open(BEV / f"{name}.csv.gz", "rt") as f:
        rows = sum(1 for _ in f) - 1
    raw, _ = ingest.read_raw(BEV / f"{name}.csv.gz", mapping=BEV_MAPPING)
    t = raw.signals["REESSVoltage"].t
    assert t.size == rows
    assert t[-1] - t[0] == pytest.approx((rows - 1) * 0.05, abs=1e-9)
    assert np.allclose(np.diff(t), 0.05, rtol=0, atol=1e-9)
    run = ingest.read(BEV / f"{name}.csv.gz", mapping=BEV_MAPPING, rate=20.0)
    assert len(run) == rows and run.duration == pytest.approx((rows - 1) * 0.05, abs=1e-9)
    if name == "10_NYCC_1":
        assert rows == 11967 and run.meta.start_time == pytest.approx(T0.timestamp(), rel=0, abs=1e-6)


def _stamps(unit: str, n: int = 601, step_s: float = 1.0) -> np.ndarray:
    """numpy datetime64[unit] stamps from T0 every ``step_s`` for (n - 1) x step_s seconds."""
    per_s = {"s": 1, "ms": 10**3, "us": 10**6, "ns": 10**9}[unit]
    start = np.datetime64(T0.replace(tzinfo=None), unit) if unit != "s" else np.datetime64(
        T0.replace(tzinfo=None, microsecond=0), "s")
    return start + (np.arange(n) * round(step_s * per_s)).astype(f"timedelta64[{unit}]")


@pytest.mark.parametrize("unit", UNITS)
def test_datetime_span_at_every_resolution(unit, tmp_path):
    """600 s of stamps are 600 s whatever unit numpy, pandas or the text holds them in."""
    stamps = _stamps(unit)
    ns = datetime_ns(stamps)
    assert ns[-1] - ns[0] == 600 * 10**9
    assert ns[0] == np.datetime64(stamps[0], "ns").astype(np.int64)  # numpy's own conversion
    series = pd.Series(stamps).astype(f"datetime64[{unit}]")
    assert np.array_equal(datetime_ns(series), ns)
    assert np.array_equal(datetime_ns(series.dt.tz_localize("UTC").dt.tz_convert("Asia/Shanghai")), ns)
    # and as text in a CSV, written to that unit's precision (pandas 3 parses to that resolution)
    digits = {"s": 0, "ms": 3, "us": 6, "ns": 9}[unit]
    text = [np.datetime_as_string(s, unit=unit).replace("T", " ") for s in stamps]
    assert digits == 0 or len(text[0].split(".")[1]) == digits
    p = tmp_path / "wall.csv"
    pd.DataFrame({"Time": text, "V": np.linspace(380, 390, stamps.size)}).to_csv(p, index=False)
    m = tmp_path / "m.toml"
    m.write_text('[time]\nsource = "Time"\nunit = "datetime"\n[channels]\n"battery.voltage" = { source = "V" }\n')
    run = ingest.read(p, mapping=m, rate=1.0)
    assert run.duration == 600.0 and len(run) == 601
    assert run.meta.start_time == ns[0] / 1e9


@pytest.mark.parametrize("tz", [None, "UTC", "Europe/Berlin"])
@pytest.mark.parametrize("unit", UNITS)
def test_parquet_timestamp_column_at_every_resolution(unit, tz, tmp_path):
    step = 1.0 if unit == "s" else 0.5
    stamps = _stamps(unit, n=round(600 / step) + 1, step_s=step)
    ns = stamps.astype("datetime64[ns]").astype(np.int64)  # the instants, UTC
    col = pa.array(ns, type=pa.timestamp("ns", tz=tz)).cast(pa.timestamp(unit, tz=tz))
    assert col.type.unit == unit
    assert np.array_equal(arrow_time_ns(pa.chunked_array([col])), ns)
    p = tmp_path / "ts.parquet"
    pq.write_table(pa.table({"stamp": col, "battery.voltage": np.linspace(380, 390, ns.size)}), p)
    m = tmp_path / "m.toml"
    m.write_text('[time]\nsource = "stamp"\n')
    run = ingest.read(p, mapping=m, rate=1 / step)
    assert run.duration == 600.0 and len(run) == stamps.size
    assert run.meta.start_time == ns[0] / 1e9


def test_bad_date_time_is_one_line_exit_2(cli, tmp_path):
    p = tmp_path / "wall.csv"
    p.write_text("Time,V\n2022-11-16 13:44:44.441,380\nnot a time,381\n2022-11-16 13:44:44.541,382\n")
    m = tmp_path / "m.toml"
    m.write_text('[time]\nsource = "Time"\nunit = "datetime"\n[channels]\n"battery.voltage" = { source = "V" }\n')
    code, out, err = cli("inspect", p, "--mapping", m)
    assert code == 2 and str(p) in err and "Time" in err and "Traceback" not in err


# -- 6: start_time -----------------------------------------------------------------------

def test_start_time_is_the_absolute_time_of_t0_after_trimming():
    """Signals on a clock whose t = 0 is POSIX 1.6e9: one starts at 2.0 s, the other at
    5.0 s, so the run (their overlap) starts at 5.0 s on that clock."""
    ta, tb = np.arange(2.0, 40.0, 0.05), np.arange(5.0, 30.0, 0.01)
    run = Run.from_signals({"battery.current": Signal(ta, np.sin(ta)), "battery.voltage": Signal(tb, 350 + tb)},
                           rate=20.0, meta=RunMeta(start_time=1.6e9))
    assert run.t[0] == 0.0 and run.meta.start_time == 1.6e9 + 5.0
    assert run["battery.voltage"][0] == pytest.approx(355.0)
    # a window keeps counting from there
    assert run.window(3.0, 10.0).meta.start_time == 1.6e9 + 8.0


def test_start_time_of_an_mcap_whose_channels_start_apart(tmp_path):
    from hevval.ingest.mcap import write_streams

    start = 1668606284.441
    t1, t2 = np.arange(0.0, 20.0, 0.05), np.arange(3.25, 20.0, 0.05)
    p = tmp_path / "apart.mcap"
    write_streams(p, [("/battery", t1, {"current": np.ones_like(t1)}),
                      ("/vehicle", t2, {"speed": np.ones_like(t2)})], start_time=start)
    run = ingest.read(p)
    assert run.meta.start_time == pytest.approx(start + 3.25, rel=0, abs=1e-6)


@pytest.mark.parametrize("suffix", [".mcap", ".csv", ".csv.gz", ".parquet"])
def test_start_time_survives_every_run_file(tmp_path, suffix):
    t = np.arange(0, 30, 0.05)
    start = T0.timestamp()
    run = Run.from_arrays(t, {"battery.current": np.sin(t), "battery.voltage": 380 + np.cos(t)},
                          meta=RunMeta(start_time=start))
    p = tmp_path / f"run{suffix}"
    ingest.write(run, p)
    back = ingest.read(p)
    assert back.meta.start_time == pytest.approx(start, rel=0, abs=1e-6)
    assert np.array_equal(back["battery.current"], run["battery.current"])
    # no start known: none written, none read
    q = tmp_path / f"nostart{suffix}"
    ingest.write(Run.from_arrays(t, {"battery.current": np.sin(t)}), q)
    assert ingest.read(q).meta.start_time is None


def test_start_time_in_every_validation_output(cli, tmp_path):
    nycc = BEV / "10_NYCC_1.csv.gz"
    outs = {k: tmp_path / f"o.{k}" for k in ("json", "html", "xml")}
    traces = {k: tmp_path / f"tr.{k}" for k in ("csv", "parquet")}
    g = tmp_path / "g.toml"
    g.write_text("[soc]\nr2 = { min = 0.5 }\n")
    cli("validate", nycc, "--mapping", BEV_MAPPING, "--json", outs["json"], "--html", outs["html"],
        "--junit", outs["xml"], "--traces", traces["csv"], "--gates", g)
    cli("validate", nycc, "--mapping", BEV_MAPPING, "--traces", traces["parquet"], "--gates", g)
    iso = "2022-11-16T13:44:44.441000+00:00"
    doc = json.loads(outs["json"].read_text())
    assert doc["input"]["start_time"] == pytest.approx(T0.timestamp(), rel=0, abs=1e-6)
    assert doc["input"]["start_time_iso"] == iso
    assert iso in outs["html"].read_text() and iso in outs["xml"].read_text()
    head, first = traces["csv"].read_text().splitlines()[:2]
    assert head.split(",")[:2] == ["t", "time_utc"] and first.split(",")[1] == "2022-11-16T13:44:44.441000000Z"
    meta = pq.read_schema(traces["parquet"]).metadata
    assert float(meta[b"hevval.start_time"]) == pytest.approx(T0.timestamp(), rel=0, abs=1e-6)


# -- property: any instants, any resolution, any text precision ------------------------------

from hypothesis import given, seed, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@seed(9)
@settings(max_examples=60, deadline=None)
@given(start_ns=st.integers(0, 4_000_000_000 * 10**9), steps=st.lists(st.integers(1, 10**12), min_size=1, max_size=20),
       unit=st.sampled_from(UNITS))
def test_datetime_ns_is_the_instant_at_any_resolution(start_ns, steps, unit):
    """Random instants (1970..2096) truncated to ``unit``: numpy datetime64, a pandas
    Series of that resolution and ISO text at that precision all give the same integer ns."""
    per = {"s": 10**9, "ms": 10**6, "us": 10**3, "ns": 1}[unit]
    ns = (start_ns + np.cumsum([0] + steps)) // per * per
    stamps = ns.astype("datetime64[ns]").astype(f"datetime64[{unit}]")
    assert np.array_equal(datetime_ns(stamps), ns)
    assert np.array_equal(datetime_ns(pd.Series(stamps)), ns)
    text = [np.datetime_as_string(s, unit=unit) for s in stamps]
    assert np.array_equal(datetime_ns(text), ns)


@seed(9)
@settings(max_examples=80, deadline=None)
@given(value=st.floats(allow_nan=True, allow_infinity=True))
def test_soc0_parser_accepts_exactly_the_socs(value):
    from hevval.core.errors import HevvalInputError
    from hevval.validation.initial import parse_soc0

    text = repr(value)
    if 0.0 <= value <= 1.0:
        assert parse_soc0(text) == value and parse_soc0(f"{value * 100!r}%") == pytest.approx(value)
    else:
        with pytest.raises(HevvalInputError, match="--soc0"):
            parse_soc0(text)
