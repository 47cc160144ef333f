"""Mapping files and the unit table."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hs

from hevval import ingest

from hevval.core import units
from hevval.core.errors import HevvalInputError
from hevval.ingest import mapping as mp


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("unit,target,value,expected", [
    ("rpm", "rad/s", 60.0, 2 * math.pi),
    ("km/h", "m/s", 36.0, 10.0),
    ("%", "1", 50.0, 0.5),
    ("deg", "rad", 180.0, math.pi),
    ("g/s", "kg/s", 1000.0, 1.0),
    ("kW", "W", 1.5, 1500.0),
    ("L/h", "kg/s", 3600.0, 0.835),  # 1 L/s of diesel at 835 kg/m^3
    ("mph", "m/s", 1.0, 0.44704),
])
def test_units(unit, target, value, expected):
    assert units.to_si(value, unit, target) == pytest.approx(expected)


def test_unit_across_dimensions_refused():
    with pytest.raises(units.UnitError, match="cannot be converted"):
        units.factor("km/h", "rad/s")
    with pytest.raises(units.UnitError, match="unknown unit"):
        units.factor("furlong/fortnight", "m/s")


def test_csv_through_mapping(tmp_path):
    log = write(tmp_path, "bench.csv", "Time_ms,EngSpd,VehSpd,PackI,Fuel,Gear\n"
                                       + "".join(f"{k * 50},{600 + k},{k * 0.36},{-k},{36.0},{1 + k // 10}\n" for k in range(40)))
    m = write(tmp_path, "m.toml", """
[time]
source = "Time_ms"
unit = "ms"
[channels]
"engine.speed" = { source = "EngSpd", unit = "rpm" }
"vehicle.speed" = { source = "VehSpd", unit = "km/h" }
"battery.current" = { source = "PackI", unit = "A", sign = -1 }
"engine.fuel_rate" = { source = "Fuel", unit = "L/h", density = 800.0 }
"amt.gear" = "Gear"
""")
    run = ingest.read(log, mapping=m)
    k = np.arange(40)
    assert run.rate == pytest.approx(20.0)
    np.testing.assert_allclose(run["engine.speed"], (600 + k) * 2 * math.pi / 60)
    np.testing.assert_allclose(run["vehicle.speed"], k * 0.1)
    np.testing.assert_allclose(run["battery.current"], k)
    np.testing.assert_allclose(run["engine.fuel_rate"], 36.0 / 3600 * 1e-3 * 800)
    assert run.kinds["amt.gear"] == "discrete"
    assert "EngSpd" not in run


def test_time_from_row_index(tmp_path):
    log = write(tmp_path, "dyno.csv", "PhaseTime,Speed\n0.1,1\n0.1,2\n0.2,3\n0.25,4\n")
    m = write(tmp_path, "m.toml", '[time]\nrate_hz = 20\n[channels]\n"vehicle.speed" = { source = "Speed", unit = "km/h" }\n')
    run = ingest.read(log, mapping=m)
    np.testing.assert_allclose(run.t, [0, 0.05, 0.1, 0.15])


@pytest.mark.parametrize("text,msg", [
    ('[channels]\n"engine.speed" = { source = "X", unit = "parsec" }', "unknown unit 'parsec'"),
    ('[channels]\n"engine.speed" = { source = "X", unit = "km/h" }', "cannot be converted"),
    ('[channels]\n"engine.speed" = { unit = "rpm" }', "needs a 'source'"),
    ('[channels]\n"engine.speed" = { source = "X", sign = 2 }', "sign must be 1 or -1"),
    ('[channels]\n"engine.speed" = { source = "X", gain = 2 }', "unknown key"),
    ('[time]\nunit = "fortnight"', "unit 'fortnight' unknown"),
    ("[channels\n", "not a valid TOML"),
])
def test_bad_mapping(tmp_path, text, msg):
    p = write(tmp_path, "m.toml", text)
    with pytest.raises(HevvalInputError, match=msg) as e:
        mp.load(p)
    assert str(p) in str(e.value)


def test_mapping_naming_absent_signal(tmp_path):
    log = write(tmp_path, "bench.csv", "t,EngSpd\n0,1\n1,2\n")
    m = write(tmp_path, "m.toml", '[channels]\n"engine.speed" = { source = "EngineSpeed", unit = "rpm" }\n')
    with pytest.raises(HevvalInputError, match="source signal 'EngineSpeed' not in .*bench.csv"):
        ingest.read(log, mapping=m)


names = hs.from_regex(r"[A-Za-z][A-Za-z0-9_]{0,12}", fullmatch=True)


@settings(max_examples=50, deadline=None)
@given(hs.dictionaries(names, hs.sampled_from(sorted(units.UNITS)), min_size=1, max_size=6),
       hs.sampled_from([1, -1]))
def test_mapping_parser_roundtrip(chans, sign):
    doc = {"channels": {f"x.{k}": {"source": k, "unit": u, "sign": sign} for k, u in chans.items()}}
    m = mp.from_dict(doc)
    assert {c.channel for c in m.channels} == set(doc["channels"])
    for c in m.channels:
        assert c.source == c.channel[2:] and c.sign == sign and c.unit == chans[c.source]


@settings(max_examples=30, deadline=None)
@given(hs.lists(hs.floats(-1e6, 1e6, allow_nan=False), min_size=2, max_size=50))
def test_csv_roundtrip_exact(tmp_path_factory, values):
    from hevval.core.run import Run

    d = tmp_path_factory.mktemp("rt")
    t = np.arange(len(values)) / 20.0
    run = Run.from_arrays(t, {"battery.voltage": np.array(values)})
    ingest.write(run, d / "r.csv")
    back = ingest.read(d / "r.csv")
    np.testing.assert_array_equal(back["battery.voltage"], run["battery.voltage"])


def test_gzipped_logs_read_like_plain_ones(tmp_path):
    import gzip

    from conftest import SAMPLE_CSV

    plain = tmp_path / "sample.csv"
    plain.write_bytes(gzip.decompress(SAMPLE_CSV.read_bytes()))
    gz = tmp_path / "sample.csv.gz"
    gz.write_bytes(gzip.compress(plain.read_bytes()))
    a, b = ingest.read(plain), ingest.read(gz)
    for n in a.names:
        np.testing.assert_array_equal(a[n], b[n])
    assert b.meta.source == str(gz)
    bad = tmp_path / "bad.csv.gz"
    bad.write_bytes(b"not gzip at all")
    with pytest.raises(HevvalInputError, match="bad.csv.gz: not a readable gzip file"):
        ingest.read(bad)
    broken = tmp_path / "broken.csv.gz"
    broken.write_bytes(gzip.compress(b"t,battery.voltage\n0,1\n0.05,x\n"))
    with pytest.raises(HevvalInputError, match=r"broken.csv.gz: column 'battery.voltage' is not numeric"):
        ingest.read(broken)
    # writing .gz is deterministic (no timestamp in the gzip header)
    ingest.write(a, tmp_path / "w1.csv.gz")
    ingest.write(a, tmp_path / "w2.csv.gz")
    assert (tmp_path / "w1.csv.gz").read_bytes() == (tmp_path / "w2.csv.gz").read_bytes()
