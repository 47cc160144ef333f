"""Fit metrics against independent references (scipy.stats.linregress, numpy)."""

import math

import numpy as np
import pytest
import scipy.stats as st
from hypothesis import given, settings
from hypothesis import strategies as hs
from hypothesis.extra.numpy import arrays

from hevval.metrics.fit import fit_metrics, lag_seconds


def rel(a, b):
    return abs(a - b) / max(abs(b), 1e-300)


@pytest.mark.parametrize("seed", range(5))
def test_against_linregress_and_numpy(seed):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=2000).cumsum() * 3 + 50
    y = rng.uniform(0.8, 1.2) * x + rng.normal(0, 2, x.size) + rng.uniform(-5, 5)
    m = fit_metrics(x, y, dt=0.05)
    r = st.linregress(x, y)
    assert rel(m.slope, r.slope) < 1e-9
    assert rel(m.offset, r.intercept) < 1e-9
    assert rel(m.r2, r.rvalue ** 2) < 1e-9
    res = y - (r.slope * x + r.intercept)
    assert rel(m.sdfe, math.sqrt(np.sum(res ** 2) / (x.size - 2))) < 1e-9
    assert rel(m.rmse, np.sqrt(np.mean((y - x) ** 2))) < 1e-9
    assert rel(m.fit_percent, 100 * (1 - np.linalg.norm(y - x) / np.linalg.norm(x - x.mean()))) < 1e-9
    assert rel(m.max_abs_error, np.max(np.abs(y - x))) < 1e-9
    assert m.n == x.size and m.reason is None


def test_lag_of_a_delayed_copy():
    rng = np.random.default_rng(3)
    x = np.convolve(rng.normal(size=3000), np.ones(20) / 20, mode="same")
    y = np.concatenate([np.zeros(7), x[:-7]])  # y lags x by 7 samples
    assert lag_seconds(x, y, 0.05) == pytest.approx(0.35)
    assert lag_seconds(y, x, 0.05) == pytest.approx(-0.35)
    assert fit_metrics(x, y, dt=0.05).lag_s == pytest.approx(0.35)


def test_perfect_fit():
    x = np.linspace(0, 10, 100) ** 2
    m = fit_metrics(x, x, dt=0.1)
    assert m.slope == pytest.approx(1) and m.offset == pytest.approx(0, abs=1e-12)
    assert m.r2 == 1.0 and m.sdfe == 0 and m.rmse == 0 and m.fit_percent == 100 and m.lag_s == 0


def test_constant_experiment_gives_nan_with_reason():
    m = fit_metrics(np.ones(50), np.linspace(0, 1, 50), dt=0.05)
    assert math.isnan(m.slope) and math.isnan(m.r2) and "constant" in m.reason
    assert m.rmse == pytest.approx(np.sqrt(np.mean((np.linspace(0, 1, 50) - 1) ** 2)))


def test_constant_simulation_r2_nan():
    m = fit_metrics(np.linspace(0, 1, 50), np.zeros(50))
    assert m.slope == 0 and math.isnan(m.r2) and "simulation is constant" in m.reason


def test_too_short_and_nan_samples():
    m = fit_metrics([1.0, 2.0], [1.0, 2.0])
    assert m.n == 2 and math.isnan(m.slope) and "only 2" in m.reason
    x = np.array([1.0, np.nan, 3.0, 4.0, 5.0])
    m = fit_metrics(x, x * 2)
    assert m.n == 4 and m.slope == pytest.approx(2.0)


finite = hs.floats(-1e3, 1e3, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, hs.integers(5, 200), elements=finite), hs.floats(0.1, 10), hs.floats(-100, 100))
def test_affine_simulation_recovers_slope_and_offset(x, a, b):
    if np.ptp(x) < 1e-3:
        return
    m = fit_metrics(x, a * x + b, dt=0.1)
    assert m.slope == pytest.approx(a, rel=1e-6)
    assert m.offset == pytest.approx(b, abs=1e-6 * (1 + abs(b)) + 1e-6 * np.max(np.abs(x)) * a)
    assert m.r2 == pytest.approx(1.0, abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, hs.integers(5, 200), elements=finite), arrays(np.float64, 200, elements=finite))
def test_bounds_and_symmetry_properties(x, noise):
    y = x + noise[: x.size]
    if np.ptp(x) < 1e-6 * (1 + np.max(np.abs(y))):
        return  # variation below the float resolution of y: slope is noise
    m = fit_metrics(x, y)
    if m.reason is None:
        assert m.r2 <= 1 + 1e-12
        assert m.sdfe >= 0 and m.rmse >= 0
        assert m.max_abs_error >= m.rmse - 1e-9
        # RMSE and max error do not depend on the order of the samples
        p = np.random.default_rng(0).permutation(x.size)
        m2 = fit_metrics(x[p], y[p])
        assert m2.rmse == pytest.approx(m.rmse) and m2.slope == pytest.approx(m.slope, rel=1e-6, abs=1e-9)


def _brute_force_lag(x, y, dt, max_lag):
    xc, yc = x - x.mean(), y - y.mean()
    n = x.size
    best, best_k = -np.inf, 0
    for k in range(-max_lag, max_lag + 1):
        ys, xs = (yc[k:], xc[:n - k]) if k >= 0 else (yc[:n + k], xc[-k:])
        c = (ys @ xs) / np.sqrt((ys @ ys) * (xs @ xs))
        if c > best + 1e-12:
            best, best_k = c, k
    return best_k * dt


@settings(max_examples=40, deadline=None)
@given(hs.integers(0, 10_000), hs.integers(-20, 20))
def test_fft_lag_equals_brute_force(seed, shift):
    rng = np.random.default_rng(seed)
    x = np.convolve(rng.normal(size=600), np.ones(5), mode="same").cumsum()
    y = np.roll(x, shift) + rng.normal(0, 0.1, x.size)
    assert lag_seconds(x, y, 0.05, 1.5) == pytest.approx(_brute_force_lag(x, y, 0.05, 30))
