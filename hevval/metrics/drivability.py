"""Drivability: longitudinal acceleration and jerk felt by the passengers (the paper's Fig. 17).

The method is the paper's: the vehicle speed is put on a uniform grid at
``rate`` (20 Hz), low-passed with a zero-phase Butterworth filter
(:func:`hevval.core.filters.lowpass`, -3 dB at ``cutoff``, 4 Hz by default) and
differentiated by central differences for the acceleration [m/s^2]; the
filtered acceleration is differentiated again for the jerk [m/s^3].

Comfort is judged against two limits, ``accel_limit`` [m/s^2] and
``jerk_limit`` [m/s^3] (1.5 each by default, usual figures for standing
passengers in a city bus).  Each stretch of consecutive samples beyond a
limit is an :class:`Event`; whether a gear shift or a clutch engagement was in
progress during it comes from boolean arrays the caller derives from the log
(see :func:`hevval.validation.drivability_of_run.drivability_of_run`).

:func:`drivability` is a pure function of arrays: no I/O, no run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hevval.core.filters import lowpass

PERCENTILES = (1, 5, 50, 95, 99)
ACCEL, JERK = "acceleration", "jerk"


@dataclass(frozen=True)
class Event:
    """A stretch of consecutive samples where |acceleration| or |jerk| exceeds its limit."""

    kind: str  # ACCEL or JERK
    start: float  # time of the first sample beyond the limit [s]
    end: float  # time of the last sample beyond the limit [s]
    peak: float  # signed value of largest magnitude in the stretch [m/s^2 or m/s^3]
    t_peak: float  # [s]
    limit: float
    shift: bool  # a gear shift was in progress at some sample of the stretch
    clutch: bool  # a clutch engagement (slip) was in progress at some sample of the stretch

    @property
    def duration(self) -> float:
        return self.end - self.start

    def as_dict(self) -> dict:
        return {"kind": self.kind, "start": self.start, "end": self.end, "peak": self.peak,
                "t_peak": self.t_peak, "limit": self.limit, "shift": self.shift, "clutch": self.clutch}


@dataclass(frozen=True)
class Stats:
    """Summary of one signal: extremes and percentiles, and the time share beyond its limit."""

    min: float
    max: float
    percentiles: dict  # {1: p1, 5: p5, ...}
    limit: float
    share_beyond: float  # fraction (0..1) of samples with |x| > limit

    def as_dict(self) -> dict:
        return {"min": self.min, "max": self.max,
                "percentiles": {f"p{p}": v for p, v in self.percentiles.items()},
                "limit": self.limit, "share_beyond": self.share_beyond}


@dataclass(frozen=True, eq=False)
class Drivability:
    """Filtered speed, acceleration and jerk on the uniform grid ``t``, their statistics and events."""

    t: np.ndarray  # [s]
    speed: np.ndarray  # filtered vehicle speed [m/s]
    acceleration: np.ndarray  # [m/s^2]
    jerk: np.ndarray  # [m/s^3]
    shift_active: np.ndarray | None  # bool on ``t``, None when not known
    clutch_active: np.ndarray | None
    rate: float  # [Hz]
    cutoff: float  # [Hz], -3 dB point of the zero-phase filter
    order: int  # of the single-pass Butterworth design
    acceleration_stats: Stats
    jerk_stats: Stats
    events: tuple[Event, ...]

    @property
    def method(self) -> str:
        """One line naming the filter, for every figure and table that shows these signals."""
        return (f"speed resampled to {self.rate:g} Hz, zero-phase Butterworth low-pass of order {self.order} "
                f"(-3 dB at {self.cutoff:g} Hz), central differences")

    def as_dict(self, arrays: bool = False) -> dict:
        """JSON-able summary; with ``arrays`` also the signals themselves."""
        d = {
            "method": self.method, "rate_hz": self.rate, "cutoff_hz": self.cutoff, "order": self.order,
            "duration_s": float(self.t[-1] - self.t[0]) if self.t.size else 0.0,
            "acceleration": {**self.acceleration_stats.as_dict(), "unit": "m/s^2"},
            "jerk": {**self.jerk_stats.as_dict(), "unit": "m/s^3"},
            "events": [e.as_dict() for e in self.events],
            # events: start, end, t_peak in s; peak and limit in the unit of their kind
            "units": {"start": "s", "end": "s", "t_peak": "s", "acceleration": "m/s^2", "jerk": "m/s^3"},
        }
        if arrays:
            d["signals"] = {"t": self.t.tolist(), "speed": self.speed.tolist(),
                            "acceleration": self.acceleration.tolist(), "jerk": self.jerk.tolist()}
        return d


def _uniform(t: np.ndarray, rate: float) -> np.ndarray:
    n = int(math.floor((t[-1] - t[0]) * rate + 1e-6)) + 1
    return t[0] + np.arange(n) / rate


def _hold(t: np.ndarray, flags, grid: np.ndarray, name: str) -> np.ndarray | None:
    """Boolean ``flags`` sampled at ``t``, held onto ``grid`` (previous value)."""
    if flags is None:
        return None
    flags = np.asarray(flags, dtype=bool)
    if flags.shape != t.shape:
        raise ValueError(f"{name} has {flags.shape} samples, time has {t.shape}")
    i = np.clip(np.searchsorted(t, grid + 1e-9, side="right") - 1, 0, t.size - 1)
    return flags[i]


def _stats(x: np.ndarray, limit: float) -> Stats:
    pct = np.percentile(x, PERCENTILES)
    return Stats(min=float(x.min()), max=float(x.max()),
                 percentiles={p: float(v) for p, v in zip(PERCENTILES, pct)},
                 limit=float(limit), share_beyond=float(np.mean(np.abs(x) > limit)))


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) index of each stretch of consecutive True samples."""
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return list(zip(starts.tolist(), ends.tolist()))


def _events(kind: str, t, x, limit, shift, clutch) -> list[Event]:
    out = []
    for i0, i1 in _runs(np.abs(x) > limit):
        seg = x[i0:i1 + 1]
        k = i0 + int(np.argmax(np.abs(seg)))
        out.append(Event(kind=kind, start=float(t[i0]), end=float(t[i1]), peak=float(x[k]), t_peak=float(t[k]),
                         limit=float(limit),
                         shift=bool(shift is not None and shift[i0:i1 + 1].any()),
                         clutch=bool(clutch is not None and clutch[i0:i1 + 1].any())))
    return out


def drivability(t, speed, *, rate: float = 20.0, cutoff: float = 4.0, order: int = 4,
                accel_limit: float = 1.5, jerk_limit: float = 1.5,
                shift_active=None, clutch_active=None) -> Drivability:
    """Acceleration and jerk of the vehicle ``speed`` [m/s] sampled at times ``t`` [s].

    ``shift_active`` and ``clutch_active`` are optional boolean arrays on ``t``
    (a gear shift / a clutch engagement in progress); they mark the events.
    Raises ``ValueError`` for fewer than 3 samples, non-increasing times,
    non-finite values, non-positive limits, or a cutoff the rate cannot carry.
    """
    t = np.asarray(t, dtype=float)
    v = np.asarray(speed, dtype=float)
    if t.ndim != 1 or t.shape != v.shape:
        raise ValueError(f"time has {t.shape} samples, speed {v.shape}")
    if t.size < 3:
        raise ValueError(f"need at least 3 samples, got {t.size}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
        raise ValueError("time and speed must be finite")
    if np.any(np.diff(t) <= 0):
        raise ValueError("time must be strictly increasing")
    if not (accel_limit > 0 and jerk_limit > 0):
        raise ValueError("comfort limits must be positive")
    if not (rate > 0 and int(order) == order and order >= 1):
        raise ValueError(f"need a positive rate and an integer order >= 1, got rate={rate}, order={order}")
    order = int(order)
    grid = _uniform(t, rate)
    if grid.size < 3:
        raise ValueError(f"the run spans fewer than 3 samples at {rate:g} Hz")
    v_grid = np.interp(grid, t, v)
    shift = _hold(t, shift_active, grid, "shift_active")
    clutch = _hold(t, clutch_active, grid, "clutch_active")
    v_f = lowpass(v_grid, rate, cutoff, order)
    dt = 1.0 / rate
    a = np.gradient(v_f, dt)
    j = np.gradient(a, dt)
    events = _events(ACCEL, grid, a, accel_limit, shift, clutch) + _events(JERK, grid, j, jerk_limit, shift, clutch)
    events.sort(key=lambda e: (e.start, e.kind))
    return Drivability(t=grid, speed=v_f, acceleration=a, jerk=j, shift_active=shift, clutch_active=clutch,
                       rate=float(rate), cutoff=float(cutoff), order=order,
                       acceleration_stats=_stats(a, accel_limit), jerk_stats=_stats(j, jerk_limit),
                       events=tuple(events))
