"""Tests that kill mutants of hevval/metrics/fit.py that the other tests let survive.

Each asserts documented behaviour against an independent reference
(scipy.stats.linregress, a direct per-lag Pearson loop, closed forms);
docs/testing.md lists which mutant each one was written for.
"""

import math

import numpy as np
import pytest
from scipy import stats

from hevval.metrics.fit import fit_metrics, lag_seconds


def _direct_lag(x, y, dt, max_lag_s):
    """The documented lag, by a loop: Pearson coefficient of the overlapping parts
    (globally centred) at every lag |k| <= max_lag_s/dt with at least 2 samples
    of overlap; a zero-energy overlap never wins; ties go to the smallest |k|."""
    xc, yc = x - x.mean(), y - y.mean()
    n = x.size
    k_max = min(n - 2, int(round(max_lag_s / dt)))
    c = {}
    for k in range(-k_max, k_max + 1):
        ys, xs = (yc[k:], xc[:n - k]) if k >= 0 else (yc[:n + k], xc[-k:])
        den = math.sqrt(float(ys @ ys) * float(xs @ xs))
        c[k] = float(ys @ xs) / den if den > 0 else -math.inf
    top = max(c.values())
    return min((k for k, v in c.items() if v >= top - 1e-12), key=abs) * dt


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("scale", [1e-6, 1.0, 1e6])
def test_lag_of_short_noisy_signals_equals_the_direct_pearson_loop(seed, scale):
    # short white-noise records: the per-lag normalisation decides the peak
    rng = np.random.default_rng(seed)
    x = rng.normal(size=40)
    shift = int(rng.integers(-12, 13))
    y = np.roll(x, shift) + rng.normal(0, 0.8, x.size)
    x, y = scale * x, scale * y + 3.0 * scale
    assert lag_seconds(x, y, 0.1, 1.5) == pytest.approx(_direct_lag(x, y, 0.1, 1.5))


@pytest.mark.parametrize("seed", range(8))
def test_a_window_longer_than_the_record_needs_two_samples_of_overlap(seed):
    rng = np.random.default_rng(100 + seed)
    x, y = rng.normal(size=10), rng.normal(size=10)
    want = _direct_lag(x, y, 1.0, 8.0)  # every lag with >= 2 samples of overlap
    assert lag_seconds(x, y, 1.0, 100.0) == pytest.approx(want)
    assert lag_seconds(x, y, 1.0, None) == pytest.approx(want)


@pytest.mark.parametrize("k", [1e-3, 1.0, 1e3])
def test_lag_of_a_delayed_speed_trace_at_any_scale(k):
    # the raw correlation of this slow trace peaks near 0 s; only the per-lag
    # normalisation finds the 1.5 s delay, whatever the unit of the signal
    t = np.arange(0, 60, 0.1)
    v = np.where(t < 30, np.minimum(t, 20) * 0.8, np.maximum(16 - (t - 30) * 0.8, 0))
    y = np.concatenate([np.zeros(15), v[:-15]])
    assert lag_seconds(k * v, k * y, 0.1) == pytest.approx(1.5)
    # the default window is +-10 s
    assert abs(lag_seconds(v, np.concatenate([np.zeros(105), v[:-105]]), 0.1)) <= 10.0 + 1e-12


def test_lag_with_a_zero_energy_overlap():
    # the simulation sits at its own mean for its second half: overlaps with only
    # that part carry no information and must neither win nor raise
    rng = np.random.default_rng(3)
    head = rng.normal(size=20)
    y = np.concatenate([head - head.mean(), np.zeros(20)])
    x = rng.normal(size=40)
    got = lag_seconds(x, y, 0.1, 2.5)
    assert math.isfinite(got) and got == pytest.approx(_direct_lag(x, y, 0.1, 2.5))


@pytest.mark.parametrize("dt", [0.1, 0.05, 0.02])
def test_lag_window_edge_is_inclusive_and_nothing_beyond_is_returned(dt):
    # 0.3 / 0.1 is 2.9999999999999996 in floating point: the edge must still count
    rng = np.random.default_rng(1)
    x = np.convolve(rng.normal(size=400), np.ones(3), mode="same")
    k = round(0.3 / dt)
    assert lag_seconds(x, np.roll(x, k), dt, 0.3) == pytest.approx(k * dt)
    assert lag_seconds(x, np.roll(x, -k), dt, 0.3) == pytest.approx(-k * dt)
    assert abs(lag_seconds(x, np.roll(x, k + 1), dt, 0.3)) <= 0.3 + 1e-12


def test_lag_ties_go_to_the_smallest_shift():
    # a signal periodic over the record matches itself at 0 and at every whole period
    t = np.arange(400) * 0.05
    x = np.sin(2 * np.pi * t / 2.0)  # period 2 s = 40 samples, 10 periods
    assert lag_seconds(x, x, 0.05, 5.0) == 0.0
    assert lag_seconds(x, np.roll(x, 5), 0.05, 5.0) == pytest.approx(0.25)


def test_unbounded_lag_search():
    rng = np.random.default_rng(2)
    x = rng.normal(size=400)
    # 15 s is outside the default +-10 s but found with max_lag_s=None
    assert lag_seconds(x, np.roll(x, 150), 0.1, None) == pytest.approx(15.0)


def test_fit_metrics_passes_the_lag_window_on():
    rng = np.random.default_rng(4)
    x = np.convolve(rng.normal(size=2000), np.ones(5), mode="same")
    y = np.roll(x, 105)  # 10.5 s at 0.1 s: just outside the default window
    assert abs(fit_metrics(x, y, dt=0.1).lag_s) <= 10.0 + 1e-12
    assert fit_metrics(x, y, dt=0.1, max_lag_s=11.0).lag_s == pytest.approx(10.5)
    assert abs(fit_metrics(x, y, dt=0.1, max_lag_s=2.0).lag_s) <= 2.0 + 1e-12
    assert fit_metrics(x, np.roll(x, 30), dt=0.1, max_lag_s=None).lag_s == pytest.approx(3.0)


def test_lag_of_a_constant_simulation_is_undefined():
    # no shift aligns a flat line better than another: NaN, so a lag gate fails
    x = np.sin(np.arange(100) * 0.1)
    assert math.isnan(fit_metrics(x, np.full(100, 2.0), dt=0.1).lag_s)


def test_shape_mismatch_names_both_shapes():
    with pytest.raises(ValueError, match=r"experiment has \(3,\) samples, simulation \(4,\)"):
        fit_metrics(np.zeros(3), np.zeros(4))


def test_a_simulation_constant_against_a_zero_mean_experiment():
    # whole periods of a sine: the experiment's mean is ~0, its amplitude 1; the
    # simulation's wiggle of 1e-13 is round-off on that scale
    x = np.sin(2 * np.pi * np.arange(200) / 50)
    m = fit_metrics(x, 1.0 + 1e-13 * np.cos(np.arange(200.0)))
    assert "simulation is constant" in m.reason and math.isnan(m.r2)


def test_a_nan_in_one_series_drops_the_pair():
    rng = np.random.default_rng(5)
    x = rng.normal(size=50)
    y = 0.8 * x + 0.3 + rng.normal(0, 0.1, 50)
    xn, yn = x.copy(), y.copy()
    xn[7], yn[20] = np.nan, np.inf
    m = fit_metrics(xn, yn)
    keep = np.ones(50, bool)
    keep[[7, 20]] = False
    ref = stats.linregress(x[keep], y[keep])
    assert m.n == 48
    assert m.slope == pytest.approx(ref.slope) and m.offset == pytest.approx(ref.intercept)
    assert m.r2 == pytest.approx(1 - np.sum((y[keep] - ref.slope * x[keep] - ref.intercept) ** 2)
                                 / np.sum((y[keep] - y[keep].mean()) ** 2))


def test_three_samples_are_enough():
    x, y = np.array([0.0, 1.0, 2.0]), np.array([0.0, 2.0, 1.0])
    m = fit_metrics(x, y, dt=1.0)  # with a sample period, so that the lag too is computed
    # closed form: slope 1/2, offset 1/2, residuals (-1/2, 1, -1/2), SS_res 3/2, SS_tot 2
    assert (m.n, m.reason) == (3, None)
    assert m.slope == pytest.approx(0.5) and m.offset == pytest.approx(0.5)
    assert m.r2 == pytest.approx(0.25) and m.sdfe == pytest.approx(math.sqrt(1.5))
    assert m.rmse == pytest.approx(math.sqrt(2 / 3)) and m.max_abs_error == pytest.approx(1.0)


def test_an_all_zero_experiment_is_constant_not_an_exception():
    y = np.array([0.0, 1.0, -2.0, 0.5])
    m = fit_metrics(np.zeros(4), y)
    assert "experiment is constant" in m.reason and math.isnan(m.slope) and math.isnan(m.fit_percent)
    # the direct error measures are still defined and reported
    assert m.n == 4
    assert m.rmse == pytest.approx(math.sqrt(np.mean(y ** 2))) and m.max_abs_error == pytest.approx(2.0)


def test_an_all_zero_simulation_has_undefined_r2_not_an_exception():
    x = np.array([0.0, 1.0, 2.0, 4.0])
    m = fit_metrics(x, np.zeros(4))
    assert "simulation is constant" in m.reason and math.isnan(m.r2)
    assert m.slope == pytest.approx(0.0) and m.rmse == pytest.approx(math.sqrt(np.mean(x ** 2)))


@pytest.mark.parametrize("level", [1e-10, 1.0, 1e10])
def test_constant_up_to_round_off_is_constant(level):
    # RMS deviation 1e-13 of the level: round-off, not a signal
    wiggle = np.sin(np.arange(100.0))
    x = level * (1 + 1e-13 * wiggle)
    y = level * (1 + 0.1 * np.cos(np.arange(100.0)))
    assert "experiment is constant" in fit_metrics(x, y).reason
    m = fit_metrics(y, x)
    assert "simulation is constant" in m.reason and math.isnan(m.r2)


@pytest.mark.parametrize("level", [1e-10, 1.0, 1e10])
def test_a_small_signal_on_a_level_is_not_constant(level):
    # RMS deviation 1e-10 of the level, 100 x the round-off threshold
    t = np.arange(100.0)
    x = level * (1 + 1.4e-10 * np.sin(t))
    y = level * (1 + 1.4e-10 * (0.9 * np.sin(t) + 0.1 * np.cos(t)))
    m = fit_metrics(x, y, dt=1.0)
    assert m.reason is None
    ref = stats.linregress(x - level, y - level)
    assert m.slope == pytest.approx(ref.slope, rel=1e-4)
    assert m.r2 == pytest.approx(ref.rvalue ** 2, rel=1e-4)


@pytest.mark.parametrize("k", [1e-15, 1e-6, 1e6])
def test_slope_r2_and_fit_are_scale_invariant(k):
    rng = np.random.default_rng(6)
    x = rng.normal(size=80)
    y = 1.1 * x + 0.2 + rng.normal(0, 0.3, 80)
    m, mk = fit_metrics(x, y), fit_metrics(k * x, k * y, dt=1.0)
    assert mk.reason is None
    assert mk.slope == pytest.approx(m.slope) and mk.r2 == pytest.approx(m.r2)
    assert mk.fit_percent == pytest.approx(m.fit_percent)
    assert mk.offset == pytest.approx(k * m.offset) and mk.sdfe == pytest.approx(k * m.sdfe)


def test_as_dict_carries_every_metric_and_the_reason():
    d = fit_metrics(np.zeros(4), np.arange(4.0)).as_dict()
    assert set(d) == {"n", "reason", "slope", "offset", "bias", "r2", "sdfe", "rmse", "fit_percent", "max_abs_error",
                      "lag_s", "coverage", "mean_x"}
    assert d["n"] == 4 and "constant" in d["reason"] and d["max_abs_error"] == 3.0
