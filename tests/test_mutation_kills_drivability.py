"""Tests that kill mutants of hevval/metrics/drivability.py (Fig. 17) that the other tests let survive:
input refusals, the grid, holding the shift/clutch flags, events and statistics, each
against a hand-made case or a direct loop."""

import numpy as np
import pytest

from hevval.metrics.drivability import ACCEL, JERK, _events, _runs, _stats, drivability


@pytest.mark.parametrize("kw, t, v, msg", [
    ({}, np.zeros((2, 5)), np.zeros((2, 5)), "samples"),
    ({}, np.arange(2.0), np.zeros(2), "at least 3"),
    ({}, np.array([0.0, 0.05, np.nan]), np.zeros(3), "finite"),
    ({}, np.arange(5.0), np.array([0, 1, np.inf, 1, 0.0]), "finite"),
    ({}, np.array([0.0, 0.1, 0.1, 0.2]), np.zeros(4), "increasing"),
    ({"jerk_limit": 0.0}, np.arange(50) / 20, np.zeros(50), "positive"),
    ({"rate": 0.0}, np.arange(50) / 20, np.zeros(50), "rate"),
    ({"order": 2.5}, np.arange(50) / 20, np.zeros(50), "order"),
    ({"order": 0}, np.arange(50) / 20, np.zeros(50), "order"),
    ({}, np.array([0.0, 0.02, 0.04, 0.06]), np.zeros(4), "fewer than 3"),
])
def test_refusals(kw, t, v, msg):
    with pytest.raises(ValueError, match=msg):
        drivability(t, v, **kw)


def test_grid_spans_the_run_despite_round_off():
    t = np.linspace(0.1, 2.3, 45)  # (2.3 - 0.1) * 20 = 43.99999999999999: 45 points, not 44
    d = drivability(t, np.ones(45), rate=20.0, cutoff=2.0, order=4.0)
    assert d.t.size == 45 and d.t[-1] == pytest.approx(2.3) and d.t[0] == 0.1
    assert d.order == 4 and isinstance(d.order, int)


def test_flags_are_held_from_the_last_sample_at_or_before_each_grid_point():
    rng = np.random.default_rng(0)
    t = np.unique(np.concatenate([[0.0, 2.0, 10.0], rng.uniform(0, 10, 60)]))  # 2.0: on a grid point
    shift = rng.random(t.size) < 0.5
    d = drivability(t, np.ones(t.size), shift_active=shift, clutch_active=~shift, rate=20.0)
    want = np.array([shift[np.flatnonzero(t <= g + 1e-12)[-1]] for g in d.t])
    np.testing.assert_array_equal(d.shift_active, want)
    np.testing.assert_array_equal(d.clutch_active, ~want)
    with pytest.raises(ValueError, match="shift_active"):
        drivability(t, np.ones(t.size), shift_active=shift[:-1])


def test_runs_at_the_ends_of_the_record():
    assert _runs(np.array([True, True, False, True])) == [(0, 1), (3, 3)]
    assert _runs(np.array([False, False])) == [] and _runs(np.array([True])) == [(0, 0)]


def test_events_signed_peak_and_flags_within_the_stretch():
    t = np.arange(8) * 0.5
    x = np.array([0.0, 2.0, -3.0, 1.0, 0.0, 1.6, 1.5, 0.0])
    shift = np.array([0, 0, 0, 1, 0, 0, 0, 1], bool)  # set only next to the first stretch
    clutch = np.array([0, 0, 0, 0, 0, 0, 1, 1], bool)
    e1, e2 = _events(ACCEL, t, x, 1.5, shift, clutch)
    assert (e1.start, e1.end, e1.peak, e1.t_peak, e1.duration) == (0.5, 1.0, -3.0, 1.0, 0.5)
    assert (e1.shift, e1.clutch) == (False, False)
    # 1.5 is at the limit, not beyond it
    assert (e2.start, e2.end, e2.peak, e2.shift, e2.clutch) == (2.5, 2.5, 1.6, False, False)
    (e,) = _events(JERK, t, x, 2.5, None, clutch)
    assert e.kind == JERK and (e.shift, e.clutch, e.limit) == (False, False, 2.5)


def test_stats_share_beyond_is_strict_and_percentiles_are_numpys():
    x = np.array([-2.0, -1.5, 0.0, 1.0, 1.5, 3.0])
    s = _stats(x, 1.5)
    assert (s.min, s.max, s.limit) == (-2.0, 3.0, 1.5) and s.share_beyond == pytest.approx(2 / 6)
    assert s.percentiles == {p: pytest.approx(np.percentile(x, p)) for p in (1, 5, 50, 95, 99)}


def test_events_are_sorted_by_start_then_kind():
    # a speed step: acceleration and jerk go beyond their limits around the same samples
    t = np.arange(400) / 20
    v = np.where(t < 10, 0.0, 3.0)
    d = drivability(t, v)
    keys = [(e.start, e.kind) for e in d.events]
    assert keys == sorted(keys) and {e.kind for e in d.events} == {ACCEL, JERK}
    assert d.as_dict()["duration_s"] == pytest.approx(t[-1])


def test_defaults_are_the_documented_ones():
    d = drivability(np.arange(100) / 20, np.zeros(100))
    assert (d.rate, d.cutoff, d.order) == (20.0, 4.0, 4)
    assert d.acceleration_stats.limit == 1.5 and d.jerk_stats.limit == 1.5


def test_smallest_valid_settings_are_accepted():
    t = np.arange(400) / 20
    v = np.sin(t)
    assert drivability(t, v, accel_limit=0.5, jerk_limit=0.5).acceleration_stats.limit == 0.5
    assert drivability(t, v, order=1).order == 1
    assert drivability(np.arange(200) / 0.8, np.sin(np.arange(200) / 20), rate=0.8, cutoff=0.1).t.size == 200
    assert drivability(np.array([0.0, 0.05, 0.1]), np.zeros(3)).t.size == 3  # a 3-sample grid is enough


def test_the_filter_order_is_used():
    rng = np.random.default_rng(0)
    t = np.arange(400) / 20
    v = np.cumsum(rng.normal(0, 0.05, 400))
    a2, a6 = drivability(t, v, order=2).acceleration, drivability(t, v, order=6).acceleration
    assert not np.allclose(a2, a6)


def test_integer_flags_are_held_as_booleans_and_named_when_wrong():
    t = np.arange(100) / 20
    state = np.where((t > 1) & (t < 2), 2, 0)  # e.g. amt.state 2 while a shift is in progress
    d = drivability(t, np.zeros(100), shift_active=state, clutch_active=state)
    assert d.shift_active.dtype == bool and d.clutch_active.dtype == bool
    np.testing.assert_array_equal(d.shift_active, state > 0)
    with pytest.raises(ValueError, match="clutch_active"):
        drivability(t, np.zeros(100), clutch_active=state[:-1])


def test_flags_before_the_second_sample_come_from_the_first():
    t = np.array([0.0, 0.33, 0.5, 1.0])
    d = drivability(t, np.zeros(4), shift_active=np.array([True, False, False, False]))
    np.testing.assert_array_equal(d.shift_active[:7], [True] * 7)  # grid 0 .. 0.30 s
    assert not d.shift_active[7:].any()


def test_flags_anywhere_inside_a_stretch_mark_its_event():
    t = np.arange(6) * 0.5
    x = np.array([0.0, 2.0, 2.0, 2.0, 0.0, 0.0])
    last = np.array([0, 0, 0, 1, 0, 0], bool)  # only on the stretch's last sample
    (e,) = _events(ACCEL, t, x, 1.5, last, last)
    assert (e.shift, e.clutch) == (True, True)


def test_clutch_flags_reach_both_kinds_of_event():
    t = np.arange(400) / 20
    v = np.where(t < 10, 0.0, 3.0)
    d = drivability(t, v, clutch_active=np.ones(400, bool))
    assert {e.kind for e in d.events} == {ACCEL, JERK}
    assert all(e.clutch and not e.shift for e in d.events)
    d = drivability(t, v, shift_active=np.ones(400, bool))
    assert {e.kind for e in d.events} == {ACCEL, JERK} and all(e.shift and not e.clutch for e in d.events)


def test_as_dict_field_names():
    t = 5.0 + np.arange(400) / 20  # a record that does not start at 0 s
    d = drivability(t, np.where(t < 15, 0.0, 3.0)).as_dict(arrays=True)
    assert set(d) == {"method", "rate_hz", "cutoff_hz", "order", "duration_s", "acceleration", "jerk", "events",
                      "units", "signals"}
    assert d["duration_s"] == pytest.approx(19.95) and d["rate_hz"] == 20.0
    assert set(d["signals"]) == {"t", "speed", "acceleration", "jerk"} and len(d["signals"]["t"]) == 400
    assert set(d["acceleration"]) == set(d["jerk"]) == {"min", "max", "percentiles", "limit", "share_beyond", "unit"}
    assert (d["acceleration"]["unit"], d["jerk"]["unit"]) == ("m/s^2", "m/s^3")
    assert set(d["jerk"]["percentiles"]) == {"p1", "p5", "p50", "p95", "p99"}
    assert set(d["events"][0]) == {"kind", "start", "end", "peak", "t_peak", "limit", "shift", "clutch"}
