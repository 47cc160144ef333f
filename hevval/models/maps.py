"""Lookup tables: 1-D curves and 2-D maps on regular (rectilinear) grids.

Both clamp to the edge of their axes instead of extrapolating: a component
map says nothing outside its measured range, and a model driven by bench data
must not invent numbers there.  The arrays are plain ``numpy`` so the compiled
simulator can use the same tables (:func:`interp2_scalar` is its twin).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Curve:
    """y(x) by linear interpolation; ``x`` strictly increasing."""

    x: np.ndarray
    y: np.ndarray

    def __call__(self, x):
        return np.interp(x, self.x, self.y)


@dataclass(frozen=True)
class Map2D:
    """z(x, y) by bilinear interpolation on the grid ``x`` (rows) by ``y`` (columns)."""

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray  # shape (len(x), len(y))

    def __call__(self, x, y):
        return interp2(self.x, self.y, self.z, x, y)


#: points per block of :func:`interp2` on long series (its dozen temporaries stay a few MB)
_BLOCK = 1 << 16


def interp2(xs: np.ndarray, ys: np.ndarray, z: np.ndarray, x, y) -> np.ndarray:
    """Bilinear interpolation of ``z`` on axes ``xs``, ``ys`` at points (x, y), clamped.

    Long 1-D series are done in blocks of :data:`_BLOCK` points (elementwise, so the
    same numbers): on a 10^7-sample log the whole-array expression needs ~12 x 80 MB."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.ndim == 1 and x.shape == y.shape and x.size > _BLOCK:
        out = np.empty(x.size)
        for a in range(0, x.size, _BLOCK):
            out[a:a + _BLOCK] = _interp2(xs, ys, z, x[a:a + _BLOCK], y[a:a + _BLOCK])
        return out
    return _interp2(xs, ys, z, x, y)


def _interp2(xs: np.ndarray, ys: np.ndarray, z: np.ndarray, x, y) -> np.ndarray:
    x = np.clip(np.asarray(x, dtype=float), xs[0], xs[-1])
    y = np.clip(np.asarray(y, dtype=float), ys[0], ys[-1])
    i = np.clip(np.searchsorted(xs, x, side="right") - 1, 0, xs.size - 2)
    j = np.clip(np.searchsorted(ys, y, side="right") - 1, 0, ys.size - 2)
    fx = (x - xs[i]) / (xs[i + 1] - xs[i])
    fy = (y - ys[j]) / (ys[j + 1] - ys[j])
    return ((1 - fx) * (1 - fy) * z[i, j] + fx * (1 - fy) * z[i + 1, j]
            + (1 - fx) * fy * z[i, j + 1] + fx * fy * z[i + 1, j + 1])


def interp1_scalar(xs, ys, x):
    """Scalar twin of :func:`numpy.interp` (clamped) for compiled loops."""
    n = xs.shape[0]
    if x <= xs[0]:
        return ys[0]
    if x >= xs[n - 1]:
        return ys[n - 1]
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xs[mid] <= x:
            lo = mid
        else:
            hi = mid
    f = (x - xs[lo]) / (xs[hi] - xs[lo])
    return ys[lo] + f * (ys[hi] - ys[lo])


def interp2_scalar(xs, ys, z, x, y):
    """Scalar twin of :func:`interp2` for compiled loops."""
    nx, ny = xs.shape[0], ys.shape[0]
    x = min(max(x, xs[0]), xs[nx - 1])
    y = min(max(y, ys[0]), ys[ny - 1])
    i = 0
    while i < nx - 2 and xs[i + 1] <= x:
        i += 1
    j = 0
    while j < ny - 2 and ys[j + 1] <= y:
        j += 1
    fx = (x - xs[i]) / (xs[i + 1] - xs[i])
    fy = (y - ys[j]) / (ys[j + 1] - ys[j])
    return ((1 - fx) * (1 - fy) * z[i, j] + fx * (1 - fy) * z[i + 1, j]
            + (1 - fx) * fy * z[i, j + 1] + fx * fy * z[i + 1, j + 1])
