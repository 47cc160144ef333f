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

The *bias* is the mean error, mean(Y − X) = (a − 1) mean(X) + b: slope, R² and
SDFE are all blind to a constant offset, the bias is not.

Samples where either series is NaN are left out of all of these, so they are
blind to a model that gives no value over part of a run; the *coverage* is the
share of the measured (finite) samples that also have a finite simulated value,
and gating it (``coverage = { min = .. }``) catches that.  The lag is computed
over the same valid samples (a masked cross-correlation), so a NaN never turns
it into NaN; when it is NaN, ``reason`` says why.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

MIN_SAMPLES = 3


@dataclass(frozen=True)
class FitMetrics:
    """Fit statistics; units of offset, bias, sdfe, rmse, max_abs_error are those of the signal."""

    n: int
    slope: float
    offset: float
    bias: float  # mean(simulation - experiment), in the signal's unit
    r2: float
    sdfe: float
    rmse: float
    fit_percent: float
    max_abs_error: float
    lag_s: float
    coverage: float  # share of the finite experiment samples with a finite simulation [-]
    mean_x: float = math.nan  # mean of the experiment over the samples scored (a relative bound's scale)
    reason: str | None = None  # why some metrics are NaN

    def as_dict(self) -> dict:
        return asdict(self)


NAMES = ("slope", "offset", "bias", "r2", "sdfe", "rmse", "fit_percent", "max_abs_error", "lag_s", "coverage")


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
    if n > _BLOCKED_FROM and 4 * k_max < _BLOCK:
        raw, ey, ex = _blocked_correlation(xc, yc, k_max)
        return _best_lag(lags, raw, ey, ex, dt)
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
    return _best_lag(lags, raw, ey, ex, dt)


#: long series (over 2^20 samples) correlate block by block over the few lags searched:
#: the whole-series FFT would need about 12 arrays of twice the series' length
_BLOCKED_FROM = 1 << 20
_BLOCK = 1 << 17


def _blocked_correlation(xc: np.ndarray, yc: np.ndarray, k_max: int):
    """``r[k] = sum_j yc[j + k] xc[j]`` for ``|k| <= k_max`` by FFTs of blocks of the series
    (exact, no wrap-around: each block of ``xc`` meets ``yc`` over its span +- ``k_max``),
    and the energies of the overlapping parts for every lag, from the ends of the series.
    Memory: a few arrays of :data:`_BLOCK` samples."""
    n, K, M = xc.size, k_max, _BLOCK
    L = M - 2 * K
    raw = np.zeros(2 * K + 1)
    for s in range(0, n, L):
        xb = xc[s:s + L]
        lo, hi = max(s - K, 0), min(s + L + K, n)
        yb = np.zeros(M)
        yb[lo - (s - K):hi - (s - K)] = yc[lo:hi]
        corr = np.fft.irfft(np.fft.rfft(yb) * np.conj(np.fft.rfft(xb, M)), M)
        raw += corr[:2 * K + 1]
    k = np.arange(-K, K + 1)
    ty, tx = float(yc @ yc), float(xc @ xc)
    head_y = np.concatenate([[0.0], np.cumsum(yc[:K] ** 2)])
    tail_y = np.concatenate([[0.0], np.cumsum(yc[::-1][:K] ** 2)])
    head_x = np.concatenate([[0.0], np.cumsum(xc[:K] ** 2)])
    tail_x = np.concatenate([[0.0], np.cumsum(xc[::-1][:K] ** 2)])
    a = np.abs(k)
    ey = np.where(k >= 0, ty - head_y[a], ty - tail_y[a])
    ex = np.where(k >= 0, tx - tail_x[a], tx - head_x[a])
    return raw, ey, ex


def _xcorr(a: np.ndarray, b: np.ndarray, k_max: int) -> np.ndarray:
    """``r[k] = sum_j a[j] b[j + k]`` for ``-k_max <= k <= k_max`` (exact, by FFT; long series block by block)."""
    n = a.size
    if n > _BLOCKED_FROM and 4 * k_max < _BLOCK:
        M, K = _BLOCK, k_max
        L = M - 2 * K
        out = np.zeros(2 * K + 1)
        for s in range(0, n, L):
            ab = a[s:s + L]
            lo, hi = max(s - K, 0), min(s + L + K, n)
            bb = np.zeros(M)
            bb[lo - (s - K):hi - (s - K)] = b[lo:hi]
            out += np.fft.irfft(np.fft.rfft(bb) * np.conj(np.fft.rfft(ab, M)), M)[:2 * K + 1]
        return out
    size = 1 << int(np.ceil(np.log2(2 * n)))
    full = np.fft.irfft(np.fft.rfft(b, size) * np.conj(np.fft.rfft(a, size)), size)
    return full[np.arange(-k_max, k_max + 1) % size]


def masked_lag_seconds(x: np.ndarray, y: np.ndarray, dt: float, max_lag_s: float | None = 10.0) -> float:
    """:func:`lag_seconds` of series with gaps (NaN): each lag's Pearson coefficient over the pairs
    (x[j], y[j + k]) in which both are finite, centred on the means of the finite samples.  With
    no NaN it is :func:`lag_seconds` (same lags, same normalisation)."""
    wx, wy = np.isfinite(x).astype(float), np.isfinite(y).astype(float)
    n = x.size
    if wx.sum() < 2 or wy.sum() < 2:
        return math.nan
    xc = np.where(wx > 0, x - x[wx > 0].mean(), 0.0)
    yc = np.where(wy > 0, y - y[wy > 0].mean(), 0.0)
    k_max = n - 2 if max_lag_s is None else min(n - 2, int(np.floor(max_lag_s / dt + 1e-9)))
    lags = np.arange(-k_max, k_max + 1)
    raw = _xcorr(xc, yc, k_max)  # xc, yc are zero where not finite: the masks are in them
    ey = _xcorr(wx, yc * yc, k_max)
    ex = _xcorr(xc * xc, wy, k_max)
    # FFT round-off leaves tiny non-zero energies where an overlap holds no finite pair
    ey = np.where(ey > 1e-9 * max(float(ey.max()), 0.0), ey, 0.0)
    ex = np.where(ex > 1e-9 * max(float(ex.max()), 0.0), ex, 0.0)
    return _best_lag(lags, raw, ey, ex, dt)


def _best_lag(lags, raw, ey, ex, dt: float) -> float:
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
    measured = np.isfinite(x)
    ok = measured & np.isfinite(y)
    n_measured = int(np.count_nonzero(measured))
    del measured
    all_ok = bool(ok.all())
    if not all_ok:
        x, y = x[ok], y[ok]
    del ok
    n = int(x.size)
    coverage = n / n_measured if n_measured else math.nan
    if n < MIN_SAMPLES:
        return _nan(n, f"only {n} valid samples (need {MIN_SAMPLES}): no metric, no lag", coverage=coverage,
                    mean_x=float(x.mean()) if n else math.nan)
    # Temporaries are dropped as soon as their sums are taken: on a 10^7-sample run each
    # one is 80 MB (the same expressions as before, so the same numbers).
    e = y - x
    bias = float(np.mean(e))
    rmse = float(np.sqrt(np.mean(e * e)))
    max_abs = float(np.max(np.abs(e)))
    e_norm = float(np.linalg.norm(e))
    del e
    xm, ym = x.mean(), y.mean()
    dx = x - xm
    sxx = float(dx @ dx)
    dy = y - ym
    syy = float(dy @ dy)
    sxy = float(dx @ dy)
    del dx, dy
    scale = max(abs(xm), float(np.max(np.abs(x))), 1e-300)
    if sxx <= (1e-12 * scale) ** 2 * n:
        return _nan(n, "experiment is constant: slope, R^2, FIT and the lag are undefined", rmse=rmse,
                    max_abs_error=max_abs, bias=bias, coverage=coverage, mean_x=float(xm))
    a = sxy / sxx
    b = float(ym - a * xm)
    res = a * x
    res += b
    np.subtract(y, res, out=res)  # y - (a x + b), in one buffer
    ss_res = float(res @ res)
    del res
    sdfe = math.sqrt(ss_res / (n - 2))
    reason = None
    if syy <= (1e-12 * scale) ** 2 * n:
        r2 = math.nan
        reason = "simulation is constant: R^2 and the lag are undefined"
    else:
        r2 = 1.0 - ss_res / syy
    fit = 100.0 * (1.0 - e_norm / math.sqrt(sxx))
    # a constant simulation has no lag (0 s would claim perfect alignment)
    if reason is not None:
        lag = math.nan
    elif not dt:
        lag, reason = math.nan, "no sample period given: the lag is not computed"
    elif all_ok:
        lag = lag_seconds(x, y, dt, max_lag_s)
    else:  # over the valid samples only, in their places on the time axis
        x_full = np.asarray(experiment, dtype=float)
        y_full = np.where(np.isfinite(x_full), np.asarray(simulation, dtype=float), np.nan)
        lag = masked_lag_seconds(x_full, y_full, dt, max_lag_s)
    if math.isnan(lag) and reason is None:
        reason = "no lag: no shift within the search window correlates the series"
    return FitMetrics(n=n, slope=a, offset=b, bias=bias, r2=r2, sdfe=sdfe, rmse=rmse, fit_percent=fit,
                      max_abs_error=max_abs, lag_s=lag, coverage=coverage, mean_x=float(xm), reason=reason)
