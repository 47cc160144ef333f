"""The canonical run: one log on one uniform time base, in SI units.

A :class:`Run` is what every reader returns and what the simulator and the
emulator produce.  Readers first collect :class:`Signal` objects (each with its
own timestamps, at whatever rate the source logged it); the one resampler,
:meth:`Run.from_signals`, puts them on a common grid, one rule per channel kind:

* continuous channels: linear interpolation between neighbouring samples; across a
  *gap* (an interval longer than :func:`gap_limit`: more than :data:`GAP_FACTOR`
  times the channel's median sample interval, i.e. three or more samples missing
  in a row, and more than :data:`MIN_GAP_S`) the grid holds NaN, never a bridge;
* discrete channels (gears, states, modes): previous-value hold (a state logged on
  change holds until the next change, however long).

The grid spans the interval in which *every* channel has data (the overlap),
so no channel is ever extrapolated.  The signals as they were logged stay with
the run (:attr:`Run.native`): a check builds its own run from its own channels
alone (:meth:`Run.subset`), so its window is its channels' span and mapping
another channel never changes its score, and a check whose measured output is
sparser than the grid is scored at the measured instants.
"""

from __future__ import annotations

import hashlib
import math
import os
from dataclasses import dataclass, field, replace
from typing import Iterable, Mapping

import numpy as np

from hevval.core.channels import DISCRETE, kind_of
from hevval.core.errors import HevvalInputError

DEFAULT_RATE = 20.0  # Hz, as on the paper's bench

#: a continuous channel's interval is a gap when it is longer than GAP_FACTOR times the channel's
#: median sample interval (three or more samples missing in a row: 4 intervals; two missing are 3)
#: and longer than MIN_GAP_S: a few missed frames are bridged by interpolation, a hole is not
GAP_FACTOR = 3.5
MIN_GAP_S = 1.0


@dataclass(frozen=True)
class Signal:
    """One logged signal: sample times [s] (any origin shared by the log) and values."""

    t: np.ndarray
    v: np.ndarray
    kind: str | None = None  # None: derived from the channel name

    def __post_init__(self):
        object.__setattr__(self, "t", np.asarray(self.t, dtype=float))
        object.__setattr__(self, "v", np.asarray(self.v, dtype=float))


@dataclass(frozen=True)
class RunMeta:
    source: str | None = None  # path of the file the run came from
    sha256: str | None = None  # of that file
    # POSIX time [s] of the run's t = 0 (the start of the span every channel covers), when the
    # source knows it.  Handed to Run.from_signals it is the time of the signals' own t = 0.
    start_time: float | None = None
    extra: dict = field(default_factory=dict)  # reader-specific facts (format, topics, ...)


def iso_time(posix: float | None) -> str | None:
    """``posix`` [s since 1970, UTC] as ISO 8601 with microseconds (None stays None)."""
    if posix is None:
        return None
    import datetime as _dt

    return _dt.datetime.fromtimestamp(posix, tz=_dt.timezone.utc).isoformat(timespec="microseconds")


def file_sha256(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _check_signal(path, name: str, s: Signal) -> None:
    if s.t.ndim != 1 or s.t.shape != s.v.shape:
        raise HevvalInputError(path, f"channel '{name}': times and values differ in length")
    if s.t.size < 2:
        raise HevvalInputError(path, f"channel '{name}': fewer than 2 samples")
    if not np.all(np.isfinite(s.t)):
        raise HevvalInputError(path, f"channel '{name}': non-finite timestamp")
    dt = np.diff(s.t)
    if np.any(dt <= 0):
        i = int(np.argmax(dt <= 0))
        how = "duplicated" if dt[i] == 0 else "not increasing"
        raise HevvalInputError(path, f"channel '{name}': timestamps {how} at sample {i + 1} (t={s.t[i + 1]:.6g} s)")


def _without_gaps(path, signals: Mapping[str, Signal]) -> tuple[dict[str, Signal], dict[str, str]]:
    """NaN (or infinite) values are gaps in every format alike: those samples are left out.

    A channel left with fewer than 2 samples is dropped, not the whole log
    refused: a check that needs it reports it missing, every other check runs.
    Returns the signals and ``{dropped channel: why}``; refuses only when no
    channel is left.
    """
    out, dropped = {}, {}
    for name, s in signals.items():
        ok = np.isfinite(s.v)
        if s.v.shape == s.t.shape and not ok.all():
            s = Signal(s.t[ok], s.v[ok], s.kind)
        if s.t.ndim == 1 and s.t.shape == s.v.shape and s.t.size < 2:
            dropped[name] = f"{s.t.size} sample(s) with a value"
            continue
        out[name] = s
    if not out:
        name, why = next(iter(dropped.items()))
        raise HevvalInputError(path, f"channel '{name}': fewer than 2 samples ({why})")
    return out, dropped


def median_interval(ts: np.ndarray) -> float:
    """Median interval [s] of sample times ``ts`` (NaN for fewer than two)."""
    return float(np.median(np.diff(ts))) if ts.size >= 2 else math.nan


def gap_limit(ts: np.ndarray, median: float | None = None) -> float:
    """The longest interval [s] of sample times ``ts`` that is still interpolated across:
    :data:`GAP_FACTOR` x the median interval (``median`` when already known), at least :data:`MIN_GAP_S`."""
    if ts.size < 3:
        return math.inf  # two samples: one interval, nothing to compare it with
    return max(GAP_FACTOR * (median_interval(ts) if median is None else median), MIN_GAP_S)


def gaps_of(ts: np.ndarray, median: float | None = None) -> list[tuple[float, float]]:
    """The gaps (start, end) [s] of sample times ``ts``: intervals longer than :func:`gap_limit`."""
    lim = gap_limit(ts, median)
    if not math.isfinite(lim):
        return []
    d = np.diff(ts)
    return [(float(ts[i]), float(ts[i + 1])) for i in np.flatnonzero(d > lim)]


def _in_gap(ts: np.ndarray, grid: np.ndarray, tol: float, median: float | None = None) -> np.ndarray | None:
    """Grid points strictly inside a gap of ``ts`` (None when there is no gap)."""
    lim = gap_limit(ts, median)
    if not math.isfinite(lim):
        return None
    d = np.diff(ts)
    wide = d > lim
    if not wide.any():
        return None
    j = np.searchsorted(ts, grid + tol, side="right") - 1  # last sample at or before each point
    inside = (j >= 0) & (j < ts.size - 1)
    jj = np.clip(j, 0, ts.size - 2)
    return inside & wide[jj] & (grid > ts[jj] + tol) & (grid < ts[jj + 1] - tol)


@dataclass(frozen=True, eq=False)
class Native:
    """A run's channels as they were logged: each :class:`Signal` with its own times.

    ``signals`` are in their source's time coordinate (NaN samples left out), ``origin``
    is that coordinate's value at the run's t = 0, ``start_time`` the POSIX time of the
    coordinate's zero (when known), ``rate`` the run's grid rate [Hz]."""

    signals: Mapping[str, Signal]
    rate: float
    origin: float
    start_time: float | None = None
    #: median sample interval [s] per channel, filled when first asked (the arrays do not change)
    medians: dict = field(default_factory=dict, compare=False, repr=False)

    def sample_times(self, name: str) -> np.ndarray:
        """Native sample times of ``name`` [s] in the *run's* time (t = 0 at the run's start)."""
        return self.signals[name].t - self.origin

    def median_interval(self, name: str) -> float:
        if name not in self.medians:
            self.medians[name] = median_interval(self.signals[name].t)
        return self.medians[name]


def _hold_index(ts: np.ndarray, grid: np.ndarray, tol: float) -> np.ndarray:
    """Index of the last sample at or before each grid point (``tol`` absorbs rounding)."""
    return np.clip(np.searchsorted(ts, grid + tol, side="right") - 1, 0, ts.size - 1)


@dataclass(frozen=True)
class Run:
    """A log on a uniform time base.

    ``t`` is time in seconds from the start of the run, ``data`` maps channel
    names to arrays of the same length, in the SI units of
    :mod:`hevval.core.channels`; ``kinds`` gives each channel's kind.
    """

    t: np.ndarray
    data: Mapping[str, np.ndarray]
    kinds: Mapping[str, str]
    meta: RunMeta = RunMeta()
    #: the channels as logged (None for a run made on its grid: simulator, emulator's truth, tests)
    native: Native | None = None

    # -- construction ---------------------------------------------------------------
    @classmethod
    def from_signals(
        cls,
        signals: Mapping[str, Signal],
        rate: float = DEFAULT_RATE,
        meta: RunMeta = RunMeta(),
        path: str | os.PathLike | None = None,
        medians: dict | None = None,
    ) -> "Run":
        """Resample ``signals`` onto one grid at ``rate`` [Hz] over their common span.

        Raises :class:`HevvalInputError` (naming ``path``) on empty input,
        non-increasing or duplicated timestamps, NaN values, or channels that
        do not overlap in time.  ``medians``: the channels' median sample intervals [s] by name,
        where already known (filled in as they are computed).
        """
        from hevval.core.limits import check_grid, check_rate

        path = path if path is not None else meta.source
        rate = check_rate(path, rate)
        if not signals:
            raise HevvalInputError(path, "no channels to read")
        signals, dropped = _without_gaps(path, signals)
        checked = set()  # channels of one table share their time array: check and shift it once
        for name, s in signals.items():
            if id(s.t) not in checked:
                _check_signal(path, name, s)
                checked.add(id(s.t))
            elif s.t.shape != s.v.shape:
                _check_signal(path, name, s)
        origin = min(s.t[0] for s in signals.values())
        # the grid's size from the raw stamps, before any array the size of the grid (or a
        # shifted copy of stamps that may overflow) is made
        span = min(s.t[-1] for s in signals.values()) - max(s.t[0] for s in signals.values())
        if not np.isfinite(span):
            raise HevvalInputError(path, "time stamps span more than a float can hold")
        check_grid(path, span, rate, len(signals))
        # Times relative to the log's origin, rounded to the nanosecond, so that the
        # same log stored as decimal seconds (CSV) or integer nanoseconds (MCAP)
        # lands on exactly the same numbers.
        shifted: dict = {}
        rel = {n: shifted[id(s.t)] if id(s.t) in shifted else
               shifted.setdefault(id(s.t), np.round((s.t - origin) * 1e9) / 1e9) for n, s in signals.items()}
        t0 = max(t[0] for t in rel.values())
        t1 = min(t[-1] for t in rel.values())
        if t1 - t0 < 1.0 / rate:
            raise HevvalInputError(path, "channels do not overlap in time")
        check_grid(path, t1 - t0, rate, len(signals))
        n = int(np.floor((t1 - t0) * rate + 1e-6)) + 1
        grid = t0 + np.arange(n) / rate
        tol = 1e-6 / rate
        data, kinds, gaps = {}, {}, {}
        medians = {} if medians is None else medians
        on_grid: dict = {}  # id(times) -> already exactly the grid (a log at the rate asked): no resampling
        for name, s in signals.items():
            kind = s.kind or kind_of(name)
            ts = rel[name]
            if id(ts) not in on_grid:
                on_grid[id(ts)] = ts.size == n and np.array_equal(ts, grid)
            if on_grid[id(ts)]:
                data[name] = s.v  # what interpolation at the samples themselves gives, without a copy
            elif kind == DISCRETE:
                data[name] = s.v[_hold_index(ts, grid, tol)]
            else:
                data[name] = np.interp(grid, ts, s.v)
                if name not in medians:  # of the stamps as logged: the same whatever else the run holds
                    medians[name] = median_interval(s.t)
                hole = _in_gap(ts, grid, tol, medians[name])
                if hole is not None and hole.any():  # a hole in the log is a hole in the run
                    data[name][hole] = np.nan
                    gaps[name] = [(a - t0, b - t0) for a, b in gaps_of(ts, medians[name]) if b > t0 and a < t1]
            kinds[name] = kind
        # meta.start_time, when known, is the POSIX time of the signals' time origin (their t = 0);
        # the run's t = 0 is the start of the overlap, origin + t0 on that clock
        raw_start = None if meta.start_time is None else float(meta.start_time)
        start = None if raw_start is None else raw_start + float(origin + t0)
        extra = dict(meta.extra)
        if dropped:
            extra["dropped_channels"] = dropped
        if gaps:
            extra["gaps"] = {k: [[float(a), float(b)] for a, b in v] for k, v in gaps.items() if v}
        native = Native(signals=dict(signals), rate=rate, origin=float(origin + t0), start_time=raw_start,
                        medians=medians)
        return cls(t=grid - t0, data=data, kinds=kinds, meta=replace(meta, start_time=start, extra=extra),
                   native=native)

    @classmethod
    def from_arrays(cls, t, data: Mapping[str, Iterable[float]], meta: RunMeta = RunMeta(),
                    kinds: Mapping[str, str] | None = None) -> "Run":
        """A run from arrays already on one uniform time base ``t`` [s] (as the simulator makes)."""
        t = np.asarray(t, dtype=float)
        arrays = {k: np.asarray(v, dtype=float) for k, v in data.items()}
        for k, v in arrays.items():
            if v.shape != t.shape:
                raise ValueError(f"channel {k}: {v.shape} samples, time has {t.shape}")
        kinds = {k: (kinds or {}).get(k) or kind_of(k) for k in arrays}
        return cls(t=t - t[0], data=arrays, kinds=kinds, meta=meta)

    # -- access -------------------------------------------------------------------------
    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.data[name]
        except KeyError:
            raise KeyError(f"run has no channel '{name}'") from None

    def __contains__(self, name: object) -> bool:
        return name in self.data

    def get(self, name: str, default=None):
        return self.data.get(name, default)

    @property
    def names(self) -> list[str]:
        return sorted(self.data)

    def missing(self, names: Iterable[str]) -> list[str]:
        return [n for n in names if n not in self.data]

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def rate(self) -> float:
        """Sample rate [Hz] of the uniform grid."""
        return (self.t.size - 1) / (self.t[-1] - self.t[0]) if self.t.size > 1 else float("nan")

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if self.t.size else 0.0

    # -- derived runs -------------------------------------------------------------------
    def signals(self) -> dict[str, Signal]:
        return {n: Signal(self.t, v, self.kinds[n]) for n, v in self.data.items()}

    def resample(self, rate: float) -> "Run":
        """The same run on a grid at ``rate`` [Hz] (same rules as :meth:`from_signals`), from the
        channels as logged when the run keeps them."""
        meta = self.meta
        if self.native is not None:
            run = Run.from_signals(self.native.signals, rate=rate,
                                   meta=replace(meta, start_time=self.native.start_time))
            return replace(run, meta=replace(meta, extra=run.meta.extra))
        run = Run.from_signals(self.signals(), rate=rate, meta=replace(meta, start_time=None))
        return replace(run, meta=meta)

    @property
    def grid_rate(self) -> float:
        """The rate [Hz] the grid was made at (exactly, when the run was resampled; else from ``t``)."""
        return self.native.rate if self.native is not None else self.rate

    def subset(self, names: Iterable[str]) -> "Run":
        """The run that the channels ``names`` alone make: resampled from their logged samples
        over the span they share (the window of a check), as if the log held nothing else.

        Without logged samples (a run made on its grid) it is this run's grid with those
        channels.  Raises :class:`HevvalInputError` when the channels do not overlap in time."""
        names = list(dict.fromkeys(names))
        if self.native is None:
            return replace(self, data={n: self.data[n] for n in names}, kinds={n: self.kinds[n] for n in names})
        nat = self.native
        meta = replace(self.meta, start_time=nat.start_time,
                       extra={k: v for k, v in self.meta.extra.items() if k not in ("gaps", "dropped_channels")})
        return Run.from_signals({n: nat.signals[n] for n in names}, rate=nat.rate, meta=meta,
                                path=self.meta.source, medians=nat.medians)

    def offset_in(self, parent: "Run") -> float:
        """Where this run's t = 0 lies on ``parent``'s time axis [s] (0 when either has no logged samples)."""
        if self.native is None or parent.native is None:
            return 0.0
        return float(self.native.origin - parent.native.origin)

    def native_count(self, name: str, t0: float | None = None, t1: float | None = None) -> int:
        """Logged samples of ``name`` with ``t0 <= t <= t1`` (run time [s]); on the grid when not kept."""
        ts = self.native.sample_times(name) if self.native is not None else self.t
        lo = -math.inf if t0 is None else t0 - 1e-9
        hi = math.inf if t1 is None else t1 + 1e-9
        return int(np.count_nonzero((ts >= lo) & (ts <= hi)))

    def native_samples(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(times in run time [s], values) of ``name`` as logged; the grid when not kept."""
        if self.native is None:
            return self.t, self.data[name]
        s = self.native.signals[name]
        return self.native.sample_times(name), s.v

    def native_rate(self, name: str) -> float:
        """Median logged rate of ``name`` [Hz] (the grid's when not kept)."""
        dt = self.native.median_interval(name) if self.native is not None else median_interval(self.t)
        return 1.0 / dt if dt > 0 else math.nan

    def window(self, t0: float, t1: float) -> "Run":
        """The part of the run with ``t0 <= t <= t1`` [s]; time restarts at 0.  A window is a run
        on its grid: it does not keep the logged samples."""
        sel = (self.t >= t0 - 1e-12) & (self.t <= t1 + 1e-12)
        if sel.sum() < 2:
            raise ValueError(f"window [{t0}, {t1}] s holds fewer than 2 samples")
        return self.take(np.flatnonzero(sel))

    def take(self, idx: np.ndarray) -> "Run":
        """The grid samples ``idx`` (contiguous, increasing) as a run of their own; time restarts at 0."""
        idx = np.asarray(idx)
        if idx.size < 1:
            raise ValueError("no samples to take")
        start = None if self.meta.start_time is None else self.meta.start_time + float(self.t[idx[0]])
        sl = slice(int(idx[0]), int(idx[-1]) + 1)
        return Run(t=self.t[sl] - self.t[idx[0]], data={k: v[sl] for k, v in self.data.items()},
                   kinds=dict(self.kinds), meta=replace(self.meta, start_time=start))

    def with_channels(self, data: Mapping[str, np.ndarray], kinds: Mapping[str, str] | None = None) -> "Run":
        """A copy with channels added or replaced (arrays on this run's grid).  A channel given
        here counts as logged on the grid (so :meth:`subset` sees the new values)."""
        new = dict(self.data)
        new_kinds = dict(self.kinds)
        for k, v in data.items():
            v = np.asarray(v, dtype=float)
            if v.shape != self.t.shape:
                raise ValueError(f"channel {k}: {v.shape} samples, run has {self.t.shape}")
            new[k] = v
            new_kinds[k] = (kinds or {}).get(k) or kind_of(k)
        native = self.native
        if native is not None:
            on_grid = self.t + native.origin
            ok = {k: np.isfinite(new[k]) for k in data}
            sig = dict(native.signals)
            sig.update({k: Signal(on_grid[ok[k]], new[k][ok[k]], new_kinds[k]) for k in data})
            native = replace(native, signals=sig)
        return replace(self, data=new, kinds=new_kinds, native=native)

    def to_frame(self):
        """A pandas DataFrame with column ``t`` and one column per channel (sorted)."""
        import pandas as pd

        return pd.DataFrame({"t": self.t, **{n: self.data[n] for n in self.names}})
