"""Units travel with the data (issue 20 item 9, issue 24 item 3): hevval's Parquet fields carry
their unit in the Arrow field metadata, its MCAP schemas name every field's unit (ros2msg and JSON
Schema), ``inspect`` of hevval's own MCAP shows them, and the JSON outputs give every metric's
unit; the canonical table (hevval.core.channels) is the reference."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import SAMPLE_CSV
from hevval.core.channels import unit_of


@pytest.fixture(scope="module")
def run():
    from hevval import ingest

    return ingest.read(SAMPLE_CSV)


def test_parquet_fields_carry_their_units(run, tmp_path):
    import pyarrow.parquet as pq

    from hevval import ingest

    ingest.write(run, tmp_path / "r.parquet")
    schema = pq.read_schema(tmp_path / "r.parquet")
    got = {f.name: (f.metadata or {}).get(b"unit", b"").decode() for f in schema}
    assert got == {"t": "s", **{n: unit_of(n) for n in run.names}}
    # the units survive pandas (what a user reads the file with) and come back as the source's units
    raw = ingest.read_raw(tmp_path / "r.parquet")[0]
    assert raw.extra["units"] == {"t": "s", **{n: unit_of(n) for n in run.names}}


@pytest.mark.parametrize("encoding", ["cdr", "json"])
def test_inspect_of_hevvals_own_mcap_shows_every_unit(run, tmp_path, encoding):
    from hevval import ingest
    from hevval.ingest.survey import inspect_log

    ingest.write(run, tmp_path / "r.mcap", mcap_encoding=encoding)
    rep = inspect_log(tmp_path / "r.mcap")
    assert rep.units == {n: unit_of(n) for n in run.names}


def test_inspect_cli_prints_the_units(run, tmp_path, cli):
    from hevval import ingest

    ingest.write(run, tmp_path / "r.mcap")
    code, out, _err = cli("inspect", tmp_path / "r.mcap")
    assert code == 0
    rows = {ln.split("│")[1].strip(): ln.split("│")[-2].strip() for ln in out.splitlines() if ln.count("│") > 3}
    for name in ("battery.voltage", "engine.speed", "vehicle.speed", "engine.fuel_rate"):
        assert rows[name] == unit_of(name)


def test_a_custom_channel_keeps_the_unit_it_was_mapped_to(tmp_path):
    # a mapping's custom channel (not canonical) is written with the SI unit it was converted to
    from hevval import ingest
    from hevval.ingest._mcap_records import scan
    from hevval.ingest.mcap import schema_units

    csv = tmp_path / "log.csv"
    t = np.arange(50) * 0.1
    csv.write_text("t,TempC,PackV\n" + "".join(f"{a},{20 + a},{350 + a}\n" for a in t.tolist()))
    m = tmp_path / "m.toml"
    m.write_text('[channels]\n"battery.voltage" = { source = "PackV", unit = "V" }\n'
                 '"rig.coolant_temp" = { source = "TempC", unit = "degC" }\n')
    run = ingest.read(csv, mapping=m, rate=10.0)
    assert run.meta.extra["unit_sources"]["rig.coolant_temp"]["to"] == "K"
    ingest.write(run, tmp_path / "r.mcap")
    sc = scan(tmp_path / "r.mcap")
    units = {}
    for ch in sc.channels.values():
        units.update(schema_units(sc.schemas[ch.schema_id]))
    assert units["battery.voltage"] == "V"
    assert units.get("rig.coolant_temp") == run.meta.extra["unit_sources"]["rig.coolant_temp"]["to"]


def test_validate_json_gives_every_metric_and_gate_its_unit(tmp_path, cli):
    code, _out, _err = cli("validate", SAMPLE_CSV, "-q", "--json", tmp_path / "v.json")
    assert code in (0, 1)
    doc = json.loads((tmp_path / "v.json").read_text())
    for c in doc["checks"]:
        u = c["metric_units"]
        assert u["sdfe"] == u["rmse"] == u["offset"] == u["max_abs_error"] == c["unit"]
        assert u["slope"] == u["r2"] == "1" and u["lag_s"] == "s" and u["fit_percent"] == "%"
    units = {c["name"]: c["metric_units"] for c in doc["checks"]}
    for g in doc["gates"]:
        want = "%" if g["metric"].startswith("total_") else units[g["check"]][g["metric"]]  # Table 5 totals in %
        assert g["unit"] == want, g
