r"""Goodness of fit between an experiment X and a simulation Y (the paper's Table 3).

With X the measured and Y the simulated series (same time base), the ordinary
least-squares line Y = a X + b gives

.. math::

    a = \frac{\sum (X-\bar X)(Y-\bar Y)}{\sum (X-\bar X)^2}, \qquad b = \bar Y - a \bar X,

    SS_{res} = \sum (Y - aX - b)^2, \qquad SS_{tot} = \sum (Y - \bar Y)^2,

    R^2 = 1 - SS_{res}/SS_{tot}, \qquad SDFE = \sqrt{SS_{res}/(n-2)}.

A perfect model has a = 1, b = 0, R^2 = 1 and SDFE = 0.  Because R^2 of the
regression is blind to a constant bias or a scale error, the direct error
measures are reported too: RMSE = sqrt(mean((Y-X)^2)),
FIT = 100 (1 - ||Y-X|| / ||X - mean(X)||) [%] (as MATLAB's ``compare``), the
largest absolute error, and the lag at which the cross-correlation of X and Y
peaks (positive when the simulation lags the measurement).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

MIN_SAMPLES = 3


@dataclass(frozen=True)
class FitMetrics:
    """Fit statistics; units of offset, sdfe, rmse, max_abs_error are those of the signal."""

    n: int
    slope: float
    offset: float
    r2: float
    sdfe: float
    rmse: float
    fit_percent: float
    max_abs_error: float
    lag_s: float
    reason: str | None = None  # why some metrics are NaN

    def as_dict(self) -> dict:
        return asdict(self)


NAMES = ("slope", "offset", "r2", "sdfe", "rmse", "fit_percent", "max_abs_error", "lag_s")


def _nan(n: int, reason: str, **known) -> FitMetrics:
    vals = {k: math.nan for k in NAMES}
    vals.update(known)
    return FitMetrics(n=n, reason=reason, **vals)


def lag_seconds(x: np.ndarray, y: np.ndarray, dt: float, max_lag_s: float | None = 10.0) -> float:
    """Lag [s] maximising the normalised cross-correlation of ``x`` and ``y``.

    Positive when ``y`` is a delayed copy of ``x``.  Each lag's correlation is
    normalised by the energy of the overlapping parts (a Pearson coefficient
    per lag): the raw correlation shrinks with the overlap and would pull the
    peak of a slow, non-stationary signal (a speed trace) towards zero lag.
    The search is limited to +-``max_lag_s`` so that periodic signals do not
    pick a far-away peak.  NaN when every overlap of one signal has zero energy
    (a constant signal): no shift aligns it better than another.
    """
    xc, yc = x - x.mean(), y - y.mean()
    n = x.size
    # at least 2 samples of overlap: a single sample always "correlates" +-1
    k_max = n - 2 if max_lag_s is None else min(n - 2, int(np.floor(max_lag_s / dt + 1e-9)))
    lags = np.arange(-k_max, k_max + 1)
    # raw correlation r[k] = sum_j y[j + k] x[j] for every lag at once, by FFT
    size = 1 << int(np.ceil(np.log2(2 * n)))
    full = np.fft.irfft(np.fft.rfft(yc, size) * np.conj(np.fft.rfft(xc, size)), size)
    raw = full[lags % size]
    # energies of the overlapping parts, from cumulative sums of squares
    cy = np.concatenate([[0.0], np.cumsum(yc * yc)])
    cx = np.concatenate([[0.0], np.cumsum(xc * xc)])
    pos = lags >= 0
    ey = np.where(pos, cy[n] - cy[np.clip(lags, 0, n)], cy[np.clip(n + lags, 0, n)])
    ex = np.where(pos, cx[np.clip(n - lags, 0, n)], cx[n] - cx[np.clip(-lags, 0, n)])
    den = np.sqrt(ey * ex)
    c = np.where(den > 0, raw / np.where(den > 0, den, 1.0), -np.inf)
    if not np.isfinite(c.max()):
        return math.nan
    # ties (e.g. a constant stretch) go to the smallest |lag|
    best = np.flatnonzero(c >= c.max() - 1e-12)
    return float(lags[best[np.argmin(np.abs(lags[best]))]] * dt)


def fit_metrics(experiment, simulation, dt: float | None = None, max_lag_s: float | None = 10.0) -> FitMetrics:
    """Table-3 statistics of ``simulation`` against ``experiment``.

    Samples where either series is NaN are left out (e.g. a speed undefined in
    neutral).  ``dt`` [s] is the sample period, needed only for the lag (NaN
    without it).  Too few samples or a constant experiment give NaN metrics
    with a ``reason``, never an exception.
    """
    x = np.asarray(experiment, dtype=float)
    y = np.asarray(simulation, dtype=float)
    if x.shape != y.shape:
        raise ValueError(f"experiment has {x.shape} samples, simulation {y.shape}")
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    n = int(x.size)
    if n < MIN_SAMPLES:
        return _nan(n, f"only {n} valid samples (need {MIN_SAMPLES})")
    e = y - x
    rmse = float(np.sqrt(np.mean(e * e)))
    max_abs = float(np.max(np.abs(e)))
    xm, ym = x.mean(), y.mean()
    dx, dy = x - xm, y - ym
    sxx = float(dx @ dx)
    syy = float(dy @ dy)
    scale = max(abs(xm), float(np.max(np.abs(x))), 1e-300)
    if sxx <= (1e-12 * scale) ** 2 * n:
        return _nan(n, "experiment is constant: slope, R^2 and FIT are undefined", rmse=rmse, max_abs_error=max_abs)
    a = float(dx @ dy) / sxx
    b = float(ym - a * xm)
    res = y - (a * x + b)
    ss_res = float(res @ res)
    sdfe = math.sqrt(ss_res / (n - 2))
    reason = None
    if syy <= (1e-12 * scale) ** 2 * n:
        r2 = math.nan
        reason = "simulation is constant: R^2 is undefined"
    else:
        r2 = 1.0 - ss_res / syy
    fit = 100.0 * (1.0 - float(np.linalg.norm(e)) / math.sqrt(sxx))
    # a constant simulation has no lag (0 s would claim perfect alignment)
    lag = lag_seconds(x, y, dt, max_lag_s) if dt and bool(np.all(ok)) and reason is None else math.nan
    return FitMetrics(n=n, slope=a, offset=b, r2=r2, sdfe=sdfe, rmse=rmse, fit_percent=fit,
                      max_abs_error=max_abs, lag_s=lag, reason=reason)
