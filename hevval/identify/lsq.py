"""Least-squares machinery shared by the identifiers: piecewise-linear (hat)
bases on a knot axis, a Tikhonov penalty on neighbouring knots, a penalised
linear solve, and a covariance that survives correlated residuals.

Why not the textbook OLS covariance s^2 (X'X)^-1: residuals of a 20 Hz log are
strongly autocorrelated (an unmodelled polarisation or sensor lag wanders for
seconds), so OLS treats every sample as independent evidence and its intervals
come out 10-100 times too narrow.  :func:`sandwich_covariance` sums the scores
x_t e_t over contiguous batches twice the residual correlation length long
(batch means), which counts each correlated stretch once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: two-sided 95 % quantile of the normal distribution
Z95 = 1.959963984540054


def knot_axis(lo: float, hi: float, step: float) -> np.ndarray:
    """Knots at ``lo`` and ``hi`` (the ends of the data, so no edge knot hangs beyond it)
    and at the multiples of ``step`` between, leaving out those closer than step/3 to an end."""
    if hi - lo < 1e-12:
        hi = lo + 1e-6
    inner = np.arange(np.ceil(lo / step), np.floor(hi / step) + 1) * step
    inner = inner[(inner - lo > step / 3) & (hi - inner > step / 3)]
    return np.concatenate([[lo], inner, [hi]])


def hat_basis(x, knots: np.ndarray) -> np.ndarray:
    """Matrix (len(x) x len(knots)) of the piecewise-linear interpolation weights:
    ``hat_basis(x, k) @ y == np.interp(x, k, y)`` for x inside the knots."""
    x = np.clip(np.asarray(x, dtype=float), knots[0], knots[-1])
    j = np.clip(np.searchsorted(knots, x, side="right") - 1, 0, knots.size - 2)
    w = (x - knots[j]) / (knots[j + 1] - knots[j])
    out = np.zeros((x.size, knots.size))
    rows = np.arange(x.size)
    out[rows, j] = 1.0 - w
    out[rows, j + 1] = w
    return out


def difference_rows(n_params: int, block: slice, weight: float) -> np.ndarray:
    """Penalty rows ``weight * (x[j+1] - x[j])`` over the parameters of ``block``."""
    idx = np.arange(n_params)[block]
    rows = np.zeros((max(idx.size - 1, 0), n_params))
    for r, (a, b) in enumerate(zip(idx[:-1], idx[1:])):
        rows[r, a], rows[r, b] = -weight, weight
    return rows


def solve(x: np.ndarray, y: np.ndarray, penalty: np.ndarray | None = None,
          target: np.ndarray | None = None) -> np.ndarray:
    """argmin |X b - y|^2 + |P b - t|^2 (t = 0 unless ``target``), by a stacked QR solve."""
    if penalty is not None and penalty.size:
        t = np.zeros(penalty.shape[0]) if target is None else target
        x = np.vstack([x, penalty])
        y = np.concatenate([y, t])
    return np.linalg.lstsq(x, y, rcond=None)[0]


def correlation_length(e: np.ndarray, max_lag: int | None = None) -> int:
    """First lag [samples] at which the residual autocorrelation falls below 1/e (>= 1)."""
    e = np.asarray(e, dtype=float) - np.mean(e)
    n = e.size
    max_lag = min(n // 4, 20000) if max_lag is None else max_lag
    f = np.fft.rfft(e, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[: max_lag + 1]
    if acf[0] <= 0:
        return 1
    acf = acf / acf[0]
    below = np.nonzero(acf < np.exp(-1.0))[0]
    return int(below[0]) if below.size else max_lag


@dataclass(frozen=True)
class Covariance:
    cov: np.ndarray  # parameter covariance
    batch: int  # batch length [samples]
    n_batches: int

    @property
    def sigma(self) -> np.ndarray:
        return np.sqrt(np.maximum(np.diag(self.cov), 0.0))


def sandwich_covariance(jac: np.ndarray, e: np.ndarray, penalty: np.ndarray | None = None,
                        groups: np.ndarray | None = None) -> Covariance:
    """Covariance of penalised least-squares estimates, robust to correlated residuals.

    A^-1 S A^-1 with A = J'J + P'P and S = sum over batches b of g_b g_b',
    g_b = sum_{t in b} J_t e_t; batches are contiguous, ``2 x`` the residual
    correlation length long, and never straddle two runs (``groups`` labels the run of
    each sample).  With ``J`` the Jacobian of the model at the optimum this is
    the usual linearised covariance of nonlinear least squares too.
    """
    n, p = jac.shape
    groups = np.zeros(n, dtype=int) if groups is None else np.asarray(groups)
    batch = int(np.clip(2 * correlation_length(e), 10, max(n // 20, 10)))
    scores = jac * e[:, None]
    labels = np.empty(n, dtype=np.int64)
    start = 0
    nb = 0
    for g in np.unique(groups):
        idx = np.nonzero(groups == g)[0]
        labels[idx] = nb + (np.arange(idx.size) // batch)
        nb = int(labels[idx].max()) + 1
        start += idx.size
    sums = np.zeros((nb, p))
    np.add.at(sums, labels, scores)
    s = sums.T @ sums
    a = jac.T @ jac
    if penalty is not None and penalty.size:
        a = a + penalty.T @ penalty
    ainv = np.linalg.pinv(a)
    return Covariance(cov=ainv @ s @ ainv, batch=batch, n_batches=nb)
