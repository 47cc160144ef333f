"""Vendor DBCs as they come: one message name at two IDs, unit strings as real
files spell them (UTF-8 and cp1252 DBCs), and a mapping without ``unit`` taking
the source's own unit (DBC, MF4, Parquet field metadata)."""

from __future__ import annotations

import shutil
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from hevval import ingest

from hevval.core import units
from hevval.cli import app
from hevval.core.errors import HevvalInputError

TWO_IDS = """VERSION ""
NS_ :
BS_:
BU_: S
BO_ 1280 Radar: 8 S
 SG_ Range : 0|16@1+ (0.01,0) [0|655.35] "m" Vector__XXX
BO_ 1536 Radar: 8 S
 SG_ Range : 0|16@1+ (0.01,0) [0|655.35] "m" Vector__XXX
BO_ 256 Engine: 8 S
 SG_ Speed : 0|16@1+ (0.25,0) [0|16383.75] "{rpm}" Vector__XXX
 SG_ VehSpd : 16|16@1+ (0.01,0) [0|655.35] "{kmh}" Vector__XXX
 SG_ Coolant : 32|8@1+ (1,-40) [-40|215] "{degc}" Vector__XXX
 SG_ Load : 40|8@1+ (0.4,0) [0|100] "%" Vector__XXX
 SG_ Odd : 48|8@1+ (1,0) [0|255] "SED" Vector__XXX
 SG_ Bare : 56|8@1+ (1,0) [0|255] "" Vector__XXX
"""


def _dbc(tmp_path, encoding="cp1252", rpm="rpm", kmh="kmh", degc="°C") -> Path:
    p = tmp_path / f"vendor_{encoding}.dbc"
    p.write_bytes(TWO_IDS.format(rpm=rpm, kmh=kmh, degc=degc).encode(encoding))
    return p


def _log(tmp_path, ids=(0x600, 0x100), n=20) -> Path:
    rng = np.random.default_rng(3)
    lines = []
    for k in range(n):
        for fid in ids:
            lines.append(f"({1_700_000_000 + 0.01 * k + 0.001 * fid / 256:.6f}) can0 {fid:03X}#"
                         f"{rng.integers(0, 256, 8, dtype=np.uint8).tobytes().hex().upper()}\n")
    p = tmp_path / "v.log"
    p.write_text("".join(lines))
    return p


def _mapping(tmp_path, channels: str, name="m.toml") -> Path:
    p = tmp_path / name
    p.write_text("[channels]\n" + channels)
    return p


def _cantools(dbc, log):
    import can
    import cantools

    db = cantools.database.load_file(dbc, strict=False)
    out = {}
    for msg in can.LogReader(str(log)):
        for m in db.messages:
            if m.frame_id == msg.arbitration_id:
                for k, v in m.decode(msg.data, decode_choices=False).items():
                    out.setdefault((m.frame_id, k), []).append(v)
    return out


# ----------------------------------------------------------------------------- one name at two IDs
def test_plain_name_means_the_id_that_occurs(tmp_path):
    dbc, log = _dbc(tmp_path), _log(tmp_path, ids=(0x600, 0x100))
    ref = _cantools(dbc, log)
    m = _mapping(tmp_path, '"radar.range" = { source = "Radar.Range" }\n')
    raw, _ = ingest.read_raw(log, mapping=m, dbc=dbc)
    np.testing.assert_array_equal(raw.signals["Radar.Range"].v, ref[(0x600, "Range")])
    raw, _ = ingest.read_raw(log, dbc=dbc)  # without a mapping both are offered, by ID
    assert "Radar@0x600.Range" in raw.signals and "Radar@0x500.Range" not in raw.signals
    m = _mapping(tmp_path, '"radar.range" = { source = "Radar@0x500.Range" }\n', "m2.toml")
    with pytest.raises(HevvalInputError, match=r"no frame of message 'Radar@0x500' \(ID 0x500\) in the log"):
        ingest.read_raw(log, mapping=m, dbc=dbc)


def test_plain_name_is_an_error_naming_the_ids_only_when_both_occur(tmp_path):
    dbc, log = _dbc(tmp_path), _log(tmp_path, ids=(0x500, 0x600))
    m = _mapping(tmp_path, '"radar.range" = { source = "Radar.Range" }\n')
    out = tmp_path / "o.csv"
    res = CliRunner().invoke(app, ["ingest", str(log), "--dbc", str(dbc), "--mapping", str(m), "-o", str(out)])
    assert res.exit_code == 2 and not out.exists()
    assert res.stderr.count("\n") == 1
    assert "message 'Radar' is defined at several IDs and 0x500, 0x600 all occur" in res.stderr
    ref = _cantools(dbc, log)
    m = _mapping(tmp_path, '"radar.range" = { source = "Radar@0x500.Range" }\n', "m2.toml")
    raw, _ = ingest.read_raw(log, mapping=m, dbc=dbc)
    np.testing.assert_array_equal(raw.signals["Radar@0x500.Range"].v, ref[(0x500, "Range")])


# ----------------------------------------------------------------------------- unit strings
@pytest.mark.parametrize("spelling, si, f", [
    ("kmh", "m/s", 1 / 3.6), ("km/h", "m/s", 1 / 3.6), ("kph", "m/s", 1 / 3.6), ("KM/H", "m/s", 1 / 3.6),
    ("rpm", "rad/s", math.pi / 30), ("1/min", "rad/s", math.pi / 30), ("U/min", "rad/s", math.pi / 30),
    ("U / min", "rad/s", math.pi / 30), ("%", "1", 0.01), ("V", "V", 1.0), ("A", "A", 1.0),
    ("L/h", "m^3/s", 1e-3 / 3600), ("l/h", "m^3/s", 1e-3 / 3600), ("Nm", "N m", 1.0), ("m/s", "m/s", 1.0),
    ("m/s2", "m/s^2", 1.0), ("kW", "W", 1e3), ("bar", "Pa", 1e5),
])
def test_unit_spellings(spelling, si, f):
    assert units.si_unit(spelling) == si
    assert units.to_si([2.0], spelling)[0] == pytest.approx(2.0 * f, rel=1e-15)


@pytest.mark.parametrize("spelling", ["degC", "°C", "deg C", "Â°C"])
def test_celsius_spellings_convert_to_kelvin_with_the_offset(spelling):
    assert units.to_si([20.0], spelling)[0] == pytest.approx(293.15, abs=1e-12)


def test_mega_is_not_milli():
    with pytest.raises(units.UnitError):
        units.normalize("MV")


@pytest.mark.parametrize("encoding", ["utf-8", "cp1252"])
def test_dbc_units_in_utf8_and_cp1252_files_convert_without_a_mapping_unit(tmp_path, encoding):
    dbc, log = _dbc(tmp_path, encoding, rpm="1/min"), _log(tmp_path)
    ref = _cantools(dbc, log)
    m = _mapping(tmp_path, '"engine.speed" = { source = "Engine.Speed" }\n'
                           '"vehicle.speed" = { source = "Engine.VehSpd" }\n'
                           '"engine.coolant_temperature" = { source = "Engine.Coolant", kind = "continuous" }\n'
                           '"engine.load" = { source = "Engine.Load", kind = "continuous" }\n')
    raw, _ = ingest.read_raw(log, mapping=m, dbc=dbc)
    from hevval.ingest import mapping as mp

    uses: dict = {}
    sig = mp.apply(raw, mp.load(m), log, uses)
    np.testing.assert_allclose(sig["engine.speed"].v, np.array(ref[(0x100, "Speed")]) * math.pi / 30, rtol=1e-15)
    np.testing.assert_allclose(sig["vehicle.speed"].v, np.array(ref[(0x100, "VehSpd")]) / 3.6, rtol=1e-15)
    np.testing.assert_allclose(sig["engine.coolant_temperature"].v, np.array(ref[(0x100, "Coolant")]) + 273.15,
                               rtol=1e-15)
    np.testing.assert_allclose(sig["engine.load"].v, np.array(ref[(0x100, "Load")]) * 0.01, rtol=1e-15)
    assert uses["engine.coolant_temperature"].by == "source" and uses["engine.coolant_temperature"].to == "K"


# ----------------------------------------------------------------------------- mapping unit vs source unit
def _ingest(tmp_path, dbc, log, channels):
    m = _mapping(tmp_path, channels)
    out = tmp_path / "o.parquet"
    res = CliRunner().invoke(app, ["ingest", str(log), "--dbc", str(dbc), "--mapping", str(m), "-o", str(out)])
    return res, out


def test_mapping_unit_of_another_dimension_is_exit_2_naming_both(tmp_path):
    dbc, log = _dbc(tmp_path), _log(tmp_path)
    res, out = _ingest(tmp_path, dbc, log, '"vehicle.speed" = { source = "Engine.Speed", unit = "km/h" }\n')
    assert res.exit_code == 2 and not out.exists()
    assert res.stderr.count("\n") == 1
    assert "the mapping says unit 'km/h' (m/s) but source 'Engine.Speed' is in 'rpm' (rad/s)" in res.stderr
    assert "override_source_unit = true" in res.stderr
    # the documented override for a DBC whose unit is wrong
    res, out = _ingest(tmp_path, dbc, log, '"vehicle.speed" = { source = "Engine.Speed", unit = "km/h", '
                                           'override_source_unit = true }\n')
    assert res.exit_code == 0 and out.exists()


def test_source_unit_of_another_dimension_than_the_channel_is_exit_2(tmp_path):
    dbc, log = _dbc(tmp_path), _log(tmp_path)
    res, out = _ingest(tmp_path, dbc, log, '"vehicle.speed" = { source = "Engine.Speed" }\n')
    assert res.exit_code == 2 and not out.exists()
    assert "channel 'vehicle.speed' is in m/s but source 'Engine.Speed' is in 'rpm' (rad/s)" in res.stderr


def test_unknown_source_unit_needs_a_mapping_unit(tmp_path):
    dbc, log = _dbc(tmp_path), _log(tmp_path)
    res, _ = _ingest(tmp_path, dbc, log, '"engine.speed" = { source = "Engine.Odd" }\n')
    assert res.exit_code == 2 and "has the unit 'SED', which hevval does not know" in res.stderr
    res, _ = _ingest(tmp_path, dbc, log, '"engine.speed" = { source = "Engine.Odd", unit = "rpm" }\n')
    assert res.exit_code == 0


def test_no_source_unit_is_taken_as_si_and_said(tmp_path):
    dbc, log = _dbc(tmp_path), _log(tmp_path)
    m = _mapping(tmp_path, '"engine.speed" = { source = "Engine.Bare" }\n')
    run = ingest.read(log, mapping=m, dbc=dbc)
    assert run.meta.extra["unit_sources"]["engine.speed"] == {"found": "", "from": None, "to": "rad/s",
                                                              "by": "taken as SI"}
    res = CliRunner().invoke(app, ["inspect", str(log), "--dbc", str(dbc), "--mapping", str(m)])
    assert res.exit_code == 0
    row = next(ln for ln in res.stdout.splitlines() if "engine.speed" in ln)
    assert "Engine.Bare" in row and "taken as SI" in row


def test_parquet_field_unit_metadata_is_the_source_unit(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    t = np.arange(10) * 0.1
    v = np.linspace(0, 3000, 10)
    schema = pa.schema([pa.field("t", pa.float64()), pa.field("n_eng", pa.float64(), metadata={"unit": "rpm"})])
    p = tmp_path / "log.parquet"
    pq.write_table(pa.table({"t": t, "n_eng": v}, schema=schema), p)
    run = ingest.read(p, mapping=_mapping(tmp_path, '"engine.speed" = { source = "n_eng" }\n'), rate=10)
    np.testing.assert_allclose(run["engine.speed"], v * math.pi / 30, rtol=1e-12)


def test_mf4_channel_unit_is_the_source_unit(tmp_path):
    from asammdf import MDF, Signal

    t = np.arange(20) * 0.05
    v = np.linspace(0, 90, 20)
    mdf = MDF(version="4.10")
    mdf.append([Signal(v, t, name="VehSpd", unit="km/h")])
    p = tmp_path / "log.mf4"
    mdf.save(p, overwrite=True)
    run = ingest.read(p, mapping=_mapping(tmp_path, '"vehicle.speed" = { source = "VehSpd" }\n'), rate=20)
    np.testing.assert_allclose(run["vehicle.speed"], v / 3.6, rtol=1e-12)


def test_bench_mapping_without_units_gives_the_same_run_and_verbose_says_taken_as_si(tmp_path):
    """The emulated bench's mapping with every unit key removed: the DBC's units
    (rpm, Nm, %, km/h, g/s ...) convert to the same SI run; the unit-less
    state signals are taken as SI, and ``validate --verbose`` says so."""
    import re

    bench = Path(__file__).parents[1] / "datasets" / "bench"
    text = (bench / "ctcbc_bench.toml").read_text()
    bare = tmp_path / "bare.toml"
    shutil.copy(bench / "ctcbc_bench.dbc", tmp_path)  # files a mapping names lie in its folder
    bare.write_text(re.sub(r', unit = "[^"]*"', "", text))
    assert "unit =" not in bare.read_text()
    log = bench / "ctcbc_bench.log.gz"
    a = ingest.read(log, mapping=bench / "ctcbc_bench.toml")
    b = ingest.read(log, mapping=bare)
    assert a.names == b.names
    for n in a.names:
        np.testing.assert_array_equal(a[n], b[n], err_msg=n)
    assert b.meta.extra["unit_sources"]["engine.speed"]["by"] == "source"
    assert b.meta.extra["unit_sources"]["amt.gear"]["by"] == "taken as SI"
    res = CliRunner().invoke(app, ["validate", str(log), "--mapping", str(bare), "--verbose"])
    assert res.exit_code in (0, 1), res.output
    assert "unit of amt.gear: taken as SI (the source has no unit)" in res.stdout
    assert "unit of engine.speed: rpm -> rad/s (source)" in res.stdout
