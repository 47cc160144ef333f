"""Drivability: the filter's -3 dB point, exact derivatives of a ramp, events, shares, scaling, CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from hevval.cli import app
from hevval.validation.drivability_of_run import drivability_of_run
from hevval.core.errors import HevvalInputError
from hevval.metrics.drivability import ACCEL, JERK, drivability
from hevval.core.run import Run, RunMeta
from hevval.core.filters import lowpass

RATE = 20.0


def _amplitude(x: np.ndarray, t: np.ndarray, f: float) -> float:
    """Least-squares amplitude of the sine/cosine pair at ``f`` in ``x``."""
    basis = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t), np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(basis, x, rcond=None)
    return float(np.hypot(coef[0], coef[1]))


def _gains_db(lowpass, cutoff, order):
    t = np.arange(int(200 * RATE)) / RATE
    inner = slice(int(20 * RATE), -int(20 * RATE))  # away from the edge transients
    gain = {}
    for f in (0.5 * cutoff, cutoff, 1.5 * cutoff):
        y = lowpass(np.sin(2 * np.pi * f * t), RATE, cutoff, order)
        gain[f] = 20 * math.log10(_amplitude(y[inner], t[inner], f))
    return gain


@pytest.mark.parametrize("cutoff,order", [(4.0, 4), (2.0, 2), (1.0, 6), (6.0, 4), (3.0, 8)])
def test_zero_phase_filter_is_minus_3_db_at_the_cutoff(cutoff, order):
    gain_db = _gains_db(lowpass, cutoff, order)
    assert gain_db[cutoff] == pytest.approx(-3.0103, abs=0.01)  # |H| = 1/sqrt(2)
    assert gain_db[0.5 * cutoff] > -0.5 and gain_db[1.5 * cutoff] < -4.0


def test_drivability_filters_speed_at_minus_3_db_at_its_cutoff():
    # a sine sweep through the default 4 Hz cutoff: the filtered speed of drivability() keeps
    # the amplitude 1/sqrt(2) of a 4 Hz component, more below, less above
    t = np.arange(int(200 * RATE)) / RATE
    inner = slice(int(20 * RATE), -int(20 * RATE))
    for f, lo, hi in ((2.0, 0.99, 1.0), (4.0, 0.7060, 0.7082), (6.0, 0.0, 0.2)):
        d = drivability(t, 10 + 0.1 * np.sin(2 * np.pi * f * t))
        amp = _amplitude(d.speed[inner], t[inner], f) / 0.1
        assert lo <= amp <= hi, (f, amp)


def test_frequency_response_of_the_forward_backward_filter():
    # impulse response of the zero-phase filter, its spectrum: |H(cutoff)| = 1/sqrt(2)
    n = 1 << 14
    x = np.zeros(n)
    x[n // 2] = 1.0
    h = lowpass(x, RATE, 4.0, 4)
    freqs = np.fft.rfftfreq(n, 1 / RATE)
    mag = np.abs(np.fft.rfft(h))
    assert np.interp(4.0, freqs, mag) == pytest.approx(1 / math.sqrt(2), abs=2e-3)
    assert mag[0] == pytest.approx(1.0, abs=1e-9)


def test_constant_acceleration_ramp_gives_that_acceleration_and_zero_jerk():
    t = np.arange(0, 60, 1 / RATE)
    a0 = 0.8
    d = drivability(t, 2.0 + a0 * t)
    inner = slice(int(2 * RATE), -int(2 * RATE))
    np.testing.assert_allclose(d.acceleration[inner], a0, atol=1e-9)
    np.testing.assert_allclose(d.jerk[inner], 0.0, atol=1e-7)
    assert d.acceleration_stats.share_beyond == 0.0
    assert d.acceleration_stats.percentiles[50] == pytest.approx(a0, abs=1e-9)
    assert not [e for e in d.events if e.kind == ACCEL]


def test_speed_step_produces_acceleration_and_jerk_events_at_the_step():
    t = np.arange(0, 30, 1 / RATE)
    v = np.where(t < 10.0, 5.0, 6.0)  # a 1 m/s step: far beyond both limits after filtering
    shift = (t > 9.5) & (t < 10.5)
    d = drivability(t, v, shift_active=shift, clutch_active=np.zeros_like(t, dtype=bool))
    acc = [e for e in d.events if e.kind == ACCEL]
    jerk = [e for e in d.events if e.kind == JERK]
    assert len(acc) == 1 and jerk
    e = acc[0]
    assert e.start < 10.0 < e.end and abs(e.t_peak - 9.975) <= 0.026
    assert e.peak > 1.5 and e.peak == pytest.approx(d.acceleration.max())
    assert e.shift and not e.clutch
    assert all(9.0 < j.start and j.end < 11.0 for j in jerk)
    assert all(abs(j.peak) > 1.5 for j in jerk)
    # nothing happens away from the step
    quiet = (t < 8) | (t > 12)
    assert np.all(np.abs(d.acceleration[quiet]) < 1e-3)


def test_shares_beyond_the_limits():
    # a speed whose acceleration is a known sine: a(t) = A sin(w t); share of |a| > L is
    # 1 - (2/pi) asin(L/A) over whole periods
    f, amp = 0.05, 2.0
    t = np.arange(0, 400, 1 / RATE)
    v = 10 - amp / (2 * np.pi * f) * np.cos(2 * np.pi * f * t)
    d = drivability(t, v, accel_limit=1.5, jerk_limit=1.0)
    expected = 1 - 2 / np.pi * np.arcsin(1.5 / amp)
    assert d.acceleration_stats.share_beyond == pytest.approx(expected, abs=0.01)
    jerk_amp = amp * 2 * np.pi * f  # 0.628 < 1.0: never beyond
    assert d.jerk_stats.share_beyond == 0.0
    inner = slice(int(20 * RATE), -int(20 * RATE))
    assert np.abs(d.jerk[inner]).max() == pytest.approx(jerk_amp, rel=0.01)
    # one event per half period beyond the limit, 40 in 400 s (edge effects aside)
    n_acc = sum(e.kind == ACCEL for e in d.events)
    assert 39 <= n_acc <= 41


def test_resamples_onto_the_requested_rate():
    t = np.sort(np.random.default_rng(1).uniform(0, 50, 700))
    t[0], t[-1] = 0.0, 50.0
    d = drivability(t, 1.0 + 0.5 * t, rate=10.0, cutoff=2.0)
    assert d.t.size == 501 and d.t[1] - d.t[0] == pytest.approx(0.1)
    np.testing.assert_allclose(d.acceleration[40:-40], 0.5, atol=1e-9)


def test_rejects_bad_input():
    t = np.arange(100) / RATE
    with pytest.raises(ValueError):
        drivability(t, np.ones(99))
    with pytest.raises(ValueError):
        drivability(t, np.ones(100), cutoff=10.5)  # above Nyquist
    with pytest.raises(ValueError):
        drivability(t, np.ones(100), accel_limit=0)


@settings(max_examples=25, deadline=None)
@given(k=st.floats(min_value=-20, max_value=20).filter(lambda k: abs(k) > 1e-3),
       seed=st.integers(0, 2**16))
def test_scaling_speed_scales_acceleration_and_jerk(k, seed):
    rng = np.random.default_rng(seed)
    t = np.arange(0, 20, 1 / RATE)
    v = np.cumsum(rng.normal(0, 0.05, t.size)) + 5
    d1, dk = drivability(t, v), drivability(t, k * v)
    np.testing.assert_allclose(dk.acceleration, k * d1.acceleration, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(dk.jerk, k * d1.jerk, rtol=1e-9, atol=1e-8)


def test_as_dict_is_json_and_reports_the_filter():
    t = np.arange(0, 30, 1 / RATE)
    d = drivability(t, np.where(t < 10, 5.0, 6.0), cutoff=3.0, order=2)
    doc = json.loads(json.dumps(d.as_dict()))
    assert doc["cutoff_hz"] == 3.0 and doc["order"] == 2 and "3 Hz" in doc["method"]
    assert set(doc["acceleration"]["percentiles"]) == {"p1", "p5", "p50", "p95", "p99"}
    assert len(doc["events"]) == len(d.events)
    assert "signals" not in doc and len(d.as_dict(arrays=True)["signals"]["jerk"]) == t.size


def _run(channels: dict, source="bus.csv") -> Run:
    t = np.arange(0, 30, 1 / RATE)
    return Run.from_arrays(t, {k: f(t) for k, f in channels.items()}, meta=RunMeta(source=source))


def test_drivability_of_run_picks_shift_and_clutch_from_the_channels():
    run = _run({"vehicle.speed": lambda t: np.where(t < 10, 5.0, 6.0),
                "amt.gear": lambda t: np.where(t < 10.2, 2.0, 3.0),
                "amt.gear_cmd": lambda t: np.where(t < 9.8, 2.0, 3.0),
                "clutch.state": lambda t: np.where(t < 20, 2.0, 1.0)})
    d = drivability_of_run(run)
    acc = [e for e in d.events if e.kind == ACCEL]
    assert acc and acc[0].shift and not acc[0].clutch
    assert d.shift_active.sum() == 8 and d.clutch_active[-1]


def test_drivability_of_run_without_speed_names_the_source():
    run = _run({"battery.voltage": lambda t: 300 + 0 * t}, source="bench/run7.csv")
    with pytest.raises(HevvalInputError, match="vehicle.speed") as e:
        drivability_of_run(run)
    assert e.value.path == "bench/run7.csv"


def _csv(path, cols: dict):
    import pandas as pd

    t = np.arange(0, 30, 1 / RATE)
    pd.DataFrame({"t": t, **{k: f(t) for k, f in cols.items()}}).to_csv(path, index=False)


def test_cli_prints_summary_and_writes_json(tmp_path):
    src = tmp_path / "run.csv"
    _csv(src, {"vehicle.speed": lambda t: np.where(t < 10, 5.0, 6.0)})
    out = tmp_path / "d.json"
    res = CliRunner().invoke(app, ["drivability", str(src), "--cutoff", "3", "--json", str(out)])
    assert res.exit_code == 0, res.output
    assert "acceleration" in res.output and "-3 dB at 3 Hz" in res.output.replace("\n", " ")
    doc = json.loads(out.read_text())
    assert doc["drivability"]["cutoff_hz"] == 3.0 and doc["input"]["sha256"]
    assert doc["drivability"]["events"]


def test_cli_exits_2_with_one_line_when_speed_is_missing(tmp_path):
    src = tmp_path / "run.csv"
    _csv(src, {"battery.voltage": lambda t: 300 + 0 * t})
    res = CliRunner().invoke(app, ["drivability", str(src)])
    assert res.exit_code == 2
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "vehicle.speed" in lines[0] and str(src) in lines[0]
