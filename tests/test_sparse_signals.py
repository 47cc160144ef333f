"""Sparse and gappy signals (issue 19 items 4 and 5), on real logs.

* A polled output (the Kia EV6 BMS at 0.2 Hz) is scored at its logged instants: the effective n is the
  number of polls, the report gives the logged rate and the upsampling factor.
* Each check's window is its own channels' span: mapping another, sparse channel leaves a check's
  metrics unchanged to the last digit (the EV6 log and the MOTIVES BEV log, whose speed is thinned to a
  poll every 5 s from 50 s on), although it cuts the run's common span.
* A hole longer than the gap limit is a hole: not interpolated across, warned about, not scored.
* One resampling rule per channel kind, and the docs say the same.
"""

from __future__ import annotations

import gzip
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import DATA, ROOT
from hevval.core.run import Signal

EV6_DATA = DATA / "css-canedge" / "kia-ev6-uds"
EV6_SHARED = ROOT.parent / "shared" / "realdata" / "css-canedge" / "kia-ev6-uds"
EV6_LOG = "2F6913DB_00001089_00000001-63BEF5CD"
EV6_MAPPING = EV6_DATA / "ev6.toml"
EV6_VEHICLE = EV6_DATA / "vehicle"
BEV = ROOT / "datasets" / "realdata" / "motives_bev"
BEV_VEHICLE = ROOT / "datasets" / "vehicles" / "motives_bev"


def _ev6_logs() -> list[Path]:
    """The EV6 log as MF4 and candump, from ../shared/realdata when beside the checkout (else the copy)."""
    base = EV6_SHARED if EV6_SHARED.exists() else EV6_DATA
    return [base / f"{EV6_LOG}.MF4", base / f"{EV6_LOG}.candump.log"]


def _same(a, b) -> bool:
    """Two metric records equal to the last digit (NaN equal to NaN)."""
    da, db = a.as_dict(), b.as_dict()
    return da.keys() == db.keys() and all(
        (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y)) or x == y
        for x, y in ((da[k], db[k]) for k in da))


def _with_extra(monkeypatch, extra: dict[str, Signal]):
    """Make the mapping add ``extra`` channels to whatever it maps (a channel mapped from the same log)."""
    from hevval.ingest import mapping

    real = mapping.apply

    def apply(*args, **kwargs):
        return {**real(*args, **kwargs), **extra}

    monkeypatch.setattr(mapping, "apply", apply)


@pytest.mark.must_run_in_ci
def test_the_shared_ev6_log_is_beside_the_checkout():
    if not EV6_SHARED.exists():
        pytest.skip("../shared/realdata not beside the checkout")
    assert all(p.exists() for p in _ev6_logs())


@pytest.mark.parametrize("log", _ev6_logs(), ids=lambda p: p.suffix)
def test_a_polled_bms_is_scored_at_its_polls(log, cli, tmp_path):
    import json

    from hevval import ingest

    run = ingest.read(log, mapping=EV6_MAPPING)
    ts, _ = run.native_samples("battery.voltage")
    assert np.median(np.diff(ts)) == pytest.approx(5.0, abs=0.01)  # polled every 5 s
    code, out, err = cli("validate", log, "--mapping", EV6_MAPPING, "--vehicle", EV6_VEHICLE,
                         "--checks", "battery_voltage", "-v", "--json", tmp_path / "r.json")
    doc = json.loads((tmp_path / "r.json").read_text())
    c = doc["checks"][0]
    s = c["sampling"]
    t0, t1 = c["window_s"]
    polls = int(np.count_nonzero((ts >= t0 - 1e-9) & (ts <= t1 + 1e-9)))
    assert s["scored_at"] == "measured instants" and s["output_samples"] == polls
    assert c["metrics"]["n"] == polls < 30  # the polls, not the 2500 grid points of 125 s at 20 Hz
    assert s["grid_hz"] == 20 and s["output_hz"] == pytest.approx(0.2, rel=0.01)
    assert s["upsampling"] == pytest.approx(s["grid_samples"] / polls) and s["upsampling"] > 100
    assert "logged at 0.2 Hz" in out and "upsampling x1" in out and f"scored at its {polls} logged instants" in out
    assert code == 0, out + err


@pytest.mark.parametrize("log", _ev6_logs(), ids=lambda p: p.suffix)
def test_a_sparse_unrelated_channel_leaves_the_battery_checks_as_they_were(log, monkeypatch, vehicle):
    from hevval import ingest
    from hevval.models.params import load_vehicle
    from hevval.validation.checks import select
    from hevval.validation.pipeline import validate

    ev6 = load_vehicle(EV6_VEHICLE)
    checks = select("battery_voltage,soc")
    alone = ingest.read(log, mapping=EV6_MAPPING)
    before = validate(alone, ev6, None, checks=checks)
    # a vehicle speed polled every 10 s over the middle of the log, as a second ECU might answer
    ts, _ = alone.native_samples("battery.voltage")
    origin = alone.native.origin
    t = np.arange(ts[0] + 40.0, ts[-1] - 30.0, 10.0) + origin
    _with_extra(monkeypatch, {"vehicle.speed": Signal(t, 10.0 + 0.1 * np.arange(t.size))})
    both = ingest.read(log, mapping=EV6_MAPPING)
    assert both.duration < alone.duration - 60  # the run's common span is cut by the speed ...
    after = validate(both, ev6, None, checks=checks)
    for b, a in zip(before.checks, after.checks):  # ... the battery checks are not
        assert b.metrics.n > 0 and _same(b.metrics, a.metrics), b.name
        assert b.sampling == a.sampling and np.array_equal(b.experiment, a.experiment, equal_nan=True)
        np.testing.assert_allclose(a.t, b.t + alone.native.origin - both.native.origin, atol=1e-9)


def test_a_sparse_speed_on_a_real_bev_log_leaves_its_battery_check(tmp_path):
    """The MOTIVES BEV's NYCC log with its dyno speed thinned to one sample every 5 s, and none in the
    first 50 s: it cuts the run, not the battery_voltage check (with --soc0 ocv taken at the battery's
    own first sample)."""
    from hevval.validation.pipeline import validate_file

    with gzip.open(BEV / "10_NYCC_1.csv.gz", "rt") as f:
        df = pd.read_csv(f)
    keep = np.zeros(len(df), dtype=bool)
    keep[1000::100] = True  # 50 ms rows: from 50 s on, every 5 s
    sparse = df.copy()
    sparse.loc[~keep, "DAActualSpeed"] = np.nan
    sparse.to_csv(tmp_path / "sparse.csv", index=False)
    no_speed = tmp_path / "battery.toml"
    no_speed.write_text("\n".join(ln for ln in (BEV / "mapping.toml").read_text().splitlines()
                                  if not ln.startswith('"vehicle.speed"')) + "\n")
    opts = dict(vehicle_dir=BEV_VEHICLE, checks="battery_voltage", soc0="ocv")
    ref = validate_file(tmp_path / "sparse.csv", mapping=no_speed, **opts)
    got = validate_file(tmp_path / "sparse.csv", mapping=BEV / "mapping.toml", **opts)
    assert got.run.duration < ref.run.duration - 45  # the speed's span is the run's
    a, b = ref.check("battery_voltage"), got.check("battery_voltage")
    assert _same(a.metrics, b.metrics) and a.metrics.n > 10000
    assert ref.initial[0].value == got.initial[0].value


def _gappy_csv(tmp_path: Path, hole=(200.0, 260.0)) -> Path:
    """A battery log at 20 Hz, 600 s, whose logger lost the current for 60 s (empty cells)."""
    t = np.arange(0, 600, 0.05)
    i = 20 * np.sin(t / 9.0)
    v = 336.0 + 0.1 * i
    cur = np.where((t > hole[0]) & (t < hole[1]), np.nan, i)
    pd.DataFrame({"t": t, "battery.current": cur, "battery.voltage": v, "battery.soc": np.full(t.size, 0.6)}).to_csv(
        tmp_path / "gap.csv", index=False)
    return tmp_path / "gap.csv"


def test_a_hole_is_a_hole_warned_about_and_not_scored(tmp_path, capsys, vehicle):
    from hevval import ingest
    from hevval.validation.checks import select
    from hevval.validation.pipeline import validate

    path = _gappy_csv(tmp_path)
    run = ingest.read(path)
    err = capsys.readouterr().err
    assert "channel 'battery.current' has 1 gap(s)" in err and "longest 60 s" in err and "not interpolated" in err
    i = run["battery.current"]
    inside = (run.t > 200.0 + 1e-6) & (run.t < 260.0 - 1e-6)
    assert np.isnan(i[inside]).all() and np.isfinite(i[~inside]).all()
    assert run.meta.extra["gaps"]["battery.current"] == [[pytest.approx(200.0), pytest.approx(260.0)]]
    r = validate(run, vehicle, None, checks=select("battery_voltage"))
    c = r.check("battery_voltage")
    assert c.excluded == {"input not measured": int(inside.sum())}
    assert c.metrics.n == len(run) - int(inside.sum()) and c.metrics.coverage == 1.0
    assert not c.model_failures and any("restarted after an input gap at t = 260" in n for n in c.notes)


def test_a_short_drop_out_is_bridged(tmp_path, capsys):
    """Two missed samples (three intervals) are interpolated across, as a few lost frames are."""
    from hevval import ingest

    path = _gappy_csv(tmp_path, hole=(300.0, 300.15))  # t = 300.05, 300.10 lost
    run = ingest.read(path)
    assert "gap" not in capsys.readouterr().err
    assert np.isfinite(run["battery.current"]).all() and "gaps" not in run.meta.extra


def test_one_rule_per_channel_kind_and_the_docs_say_it():
    """continuous: linear interpolation; discrete: previous-value hold (docs/can.md used to claim
    that the polled battery channels hold)."""
    from hevval.core.run import Run

    sig = {"battery.current": Signal([0.0, 1.0, 2.0], [0.0, 10.0, 0.0]), "amt.gear": Signal([0.0, 1.0, 2.0], [1, 2, 3])}
    run = Run.from_signals(sig, rate=4.0)
    assert run["battery.current"][:5].tolist() == [0.0, 2.5, 5.0, 7.5, 10.0]
    assert run["amt.gear"][:5].tolist() == [1, 1, 1, 1, 2]
    can = (ROOT / "docs" / "can.md").read_text()
    assert "hold each value until the next" not in can and "linearly interpolated between the\npolls" in can
