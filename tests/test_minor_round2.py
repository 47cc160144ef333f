"""Issue 20, item 10: the minor defects, each with its test."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest
from typer.testing import CliRunner

from conftest import ROOT
from hevval import ingest
from hevval.cli import app
from hevval.core import units

EV6 = ROOT / "tests" / "data" / "css-canedge" / "kia-ev6-uds"
EV6_LOG = EV6 / "2F6913DB_00001089_00000001-63BEF5CD.candump.log"
BEV = ROOT / "datasets" / "realdata" / "motives_bev"


@pytest.mark.parametrize("unit, value, pascal", [
    ("psi", 1.0, 4.4482216152605 / 0.0254 ** 2),  # lbf / in^2 by the definitions of the pound-force and inch
    ("PSI", 30.0, 30 * 6894.757293168361),
    ("lbf/in^2", 2.0, 2 * 6894.757293168361),
    ("bar", 2.5, 2.5e5), ("Bar", 1.0, 1e5), ("kPa", 101.325, 101325.0), ("kpa", 1.0, 1e3), ("MPa", 0.2, 2e5),
])
def test_pressure_units(unit, value, pascal):
    assert units.to_si(value, unit, "Pa") == pytest.approx(pascal, rel=1e-15)


def test_a_mapped_pressure_in_psi_reads_as_pascal(tmp_path):
    p = tmp_path / "tyre.csv"
    p.write_text("t,Tyre\n0,30\n1,31\n2,32\n")
    m = tmp_path / "m.toml"
    m.write_text('[channels]\n"tyre.pressure" = { source = "Tyre", unit = "psi" }\n')
    run = ingest.read(p, mapping=m, rate=1.0)
    np.testing.assert_allclose(run["tyre.pressure"], np.array([30, 31, 32]) * 6894.757293168361, rtol=1e-15)


def test_the_candump_start_time_has_no_float_artefact(tmp_path):
    """The log's first frame is at (1673458915.063000): the start is written .063000000, not
    the float's binary expansion .062999964, and reads back to the same float."""
    first = EV6_LOG.read_text().split(")")[0].lstrip("(")
    out = tmp_path / "raw.csv"
    m = EV6 / "ev6.toml"
    res = CliRunner().invoke(app, ["ingest", str(EV6_LOG), "--mapping", str(m), "-o", str(out), "--raw"])
    assert res.exit_code == 0, res.output
    sec, frac = first.split(".")
    raw, _ = ingest.read_raw(out)
    assert raw.start_time == float(first)
    pq = tmp_path / "raw.parquet"
    CliRunner().invoke(app, ["ingest", str(EV6_LOG), "--mapping", str(m), "-o", str(pq), "--raw"])
    import pyarrow.parquet as pqm

    text = pqm.read_schema(pq).metadata[b"hevval.start_time"].decode()
    assert text.endswith(f".{frac.ljust(9, '0')}+00:00"), text  # before: ...062999964+00:00
    assert ingest.read_raw(pq)[0].start_time == float(first)


def test_skip_reasons_and_soc0(tmp_path):
    """Without --soc0 a check that needs only the SOC at t = 0 says so and suggests --soc0; with
    --soc0 the reason never lists battery.soc as missing."""
    from hevval.models.params import load_vehicle
    from hevval.validation.checks import BY_NAME
    from hevval.validation.pipeline import validate

    run = ingest.read(BEV / "10_NYCC_1.csv.gz", mapping=BEV / "mapping.toml")
    veh = load_vehicle(ROOT / "datasets" / "vehicles" / "motives_bev")
    check = (BY_NAME["battery_voltage"],)
    r = validate(run, veh, checks=check).checks[0]
    assert r.status == "skipped" and "battery.soc" in r.reason and "--soc0" in r.reason
    no_current = ingest.Run.from_arrays(run.t, {"battery.voltage": run["battery.voltage"]},
                                        meta=run.meta)
    for soc0 in ("ocv", 0.7):
        r = validate(no_current, veh, checks=check, soc0=soc0).checks[0]
        assert r.status == "skipped" and "battery.current" in r.reason and "battery.soc" not in r.reason, r.reason


def test_soc0_ocv_far_outside_the_identified_range_warns_naming_both(tmp_path, capsys):
    """A vehicle identified on SOC 0.50..0.53 ([provenance.battery]'s measured OCV knots), a run
    that starts at a voltage its OCV table places at about SOC 0.9: a warning names both."""
    from hevval.models.params import load_vehicle
    from hevval.validation.initial import identified_soc_range, resolve_soc0

    d = tmp_path / "pack"
    shutil.copytree(ROOT / "datasets" / "vehicles" / "motives_bev", d)
    (d / "vehicle.toml").write_text((d / "vehicle.toml").read_text() + '''
[provenance.battery]
runs = ["train.csv"]
notes = []
parameters = [
  { name = "ocv@0.500", value = 380.0, unit = "V", lo = 379.0, hi = 381.0, measured = true, at = 0.5 },
  { name = "ocv@0.530", value = 381.0, unit = "V", lo = 380.0, hi = 382.0, measured = true, at = 0.53 },
  { name = "ocv@0.900", value = 390.0, unit = "V", lo = 300.0, hi = 480.0, measured = false, at = 0.9 },
]
''')
    veh = load_vehicle(d)
    assert identified_soc_range(veh) == (0.5, 0.53)
    run = ingest.read(BEV / "10_NYCC_1.csv.gz", mapping=BEV / "mapping.toml")
    iv = resolve_soc0("ocv", run, veh)
    err = capsys.readouterr().err
    assert not 0.45 <= iv.value <= 0.58
    assert f"initial SOC at {iv.value:.3f}, far outside the SOC range 0.500..0.530" in err
    # inside the range (give the range around the run's own start): no warning
    run_soc = iv.value
    (d / "vehicle.toml").write_text((d / "vehicle.toml").read_text().replace("at = 0.5 }", f"at = {run_soc:.3f} }}"))
    resolve_soc0("ocv", run, load_vehicle(d))
    assert "far outside" not in capsys.readouterr().err


def test_identify_takes_dbc(tmp_path):
    m = tmp_path / "ev6.toml"
    m.write_text("\n".join(ln for ln in (EV6 / "ev6.toml").read_text().splitlines() if not ln.startswith("dbc")))
    args = ["identify", "battery", str(EV6_LOG), "--mapping", str(m), "--model", "rint", "--capacity-ah", "200",
            "-o", str(tmp_path / "out")]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 2 and "need a DBC file" in res.stderr  # without --dbc, as validate says
    res = CliRunner().invoke(app, args + ["--dbc", str(EV6 / "kia_ev6_bms_uds_handwritten.dbc")])
    # read and decoded: what stops it now is the log itself (a short parked EV6 log of 125 s)
    assert res.exit_code == 2 and "too flat for battery identification" in res.stderr, res.stderr
    assert not (tmp_path / "out").exists()
