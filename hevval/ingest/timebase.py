"""Wall-clock time columns as integer nanoseconds, whatever the library's resolution.

pandas 2 parses date-times to nanoseconds, pandas 3 to the resolution the
strings need (s, ms or us), and Arrow stores timestamps in s, ms, us or ns.
Reading the integer behind any of them as nanoseconds is what turned a 600 s
log into 0.6 s.  Everything here goes through numpy's ``datetime64[ns]``
conversion, which scales by the source unit, so the result is the same
integer nanoseconds since 1970-01-01 UTC for every resolution.

Stamps without a time zone are taken as UTC unless the mapping names the
lab clock's zone (``[time] timezone = "Europe/Berlin"``, an IANA name): they
are then local times of that zone, daylight saving included (a stamp of the
hour the clocks skip is refused; the hour they repeat is placed in order).
Stamps that carry their own offset keep it.

Repeated stamps (a logger writing two rows in one clock tick) are refused by
default, naming the time column, how many and the first rows; ``[time]
duplicates = "first" | "last" | "mean"`` keeps the first or last row of each
repeat, or their mean (:func:`collapse_repeats`).
"""

from __future__ import annotations

import numpy as np

from hevval.core.errors import HevvalInputError


def _ns(values: np.ndarray) -> np.ndarray:
    """int64 ns since the epoch from a numpy datetime64 array of any unit."""
    return values.astype("datetime64[ns]").astype(np.int64)


def datetime_ns(values, path=None, name: str = "time", zone: str | None = None) -> np.ndarray:
    """Date-time strings, pandas date-times or numpy datetime64 values -> int64 ns (UTC).

    Stamps without a zone are local times of ``zone`` (an IANA name), or UTC without one;
    stamps with their own offset keep it.  A value that is not a date-time, or an empty
    stamp, is a :class:`HevvalInputError` naming ``path``, the column and the row.
    """
    import pandas as pd

    series = pd.Series(values)
    try:
        ts = pd.Series(pd.to_datetime(series, utc=zone is None))
    except (ValueError, TypeError, OverflowError) as e:
        if zone is None:
            raise HevvalInputError(path, f"time column '{name}' is not a date-time: {e}") from None
        try:  # a mix of stamps with and without an offset: each placed by its own kind
            ts = pd.Series([_one_stamp(v, zone) for v in series])
        except (ValueError, TypeError, OverflowError) as e2:
            raise HevvalInputError(path, f"time column '{name}' is not a date-time: {e2}") from None
    bad = ts.isna().to_numpy()
    if bad.any():
        i = int(np.argmax(bad))
        raise HevvalInputError(path, f"time column '{name}': empty or unreadable date-time at data row {i + 1}")
    if ts.dt.tz is None:  # naive stamps: local times of the lab clock's zone
        return localize_ns(_ns(ts.to_numpy()), zone, path, name)
    # tz-aware -> naive UTC datetime64[unit] -> ns
    return _ns(ts.dt.tz_convert("UTC").dt.tz_localize(None).to_numpy())


def _one_stamp(v, zone: str):
    import pandas as pd

    s = pd.Timestamp(v)
    return (s.tz_localize(zone) if s.tzinfo is None else s).tz_convert("UTC")


def localize_ns(ns: np.ndarray, zone: str | None, path=None, name: str = "time") -> np.ndarray:
    """Naive stamps (int64 ns of a wall clock) -> ns since the epoch, UTC: the clock's
    readings in ``zone`` (None: the clock shows UTC).  In the hour the clocks go back the
    stamps repeat and are placed by their order; a stamp in the hour they skip does not
    exist and is refused, naming the row."""
    ns = np.asarray(ns, dtype=np.int64)
    if zone is None:
        return ns
    import pandas as pd

    idx = pd.DatetimeIndex(ns.astype("datetime64[ns]"))
    try:
        local = idx.tz_localize(zone, ambiguous="infer", nonexistent="raise")
    except ValueError:  # a stamp the clocks skip, or repeated hours whose order does not tell them apart
        flags = np.zeros(idx.size, dtype=bool)
        gone = np.asarray(idx.tz_localize(zone, ambiguous=flags, nonexistent="NaT").isna())
        what = "does not exist in"
        if not gone.any():
            gone = np.asarray(idx.tz_localize(zone, ambiguous="NaT", nonexistent="shift_forward").isna())
            what = "is in the hour the clocks go back and cannot be placed in"
        i = int(np.argmax(gone))
        raise HevvalInputError(path, f"time column '{name}': the stamp {idx[i]} at data row {i + 1} {what} "
                                     f"{zone} (daylight saving)") from None
    return np.asarray(local.tz_convert("UTC").asi8, dtype=np.int64)


def seconds_from_ns(ns: np.ndarray) -> tuple[np.ndarray, float]:
    """(t [s] from the first stamp, POSIX time [s] of that stamp).

    The difference is taken in integers, so ms or us stamps stay exact to the
    last digit before the one division to seconds.
    """
    ns = np.asarray(ns, dtype=np.int64)
    return (ns - ns[0]) / 1e9, int(ns[0]) / 1e9


def arrow_time_ns(column, zone: str | None = None, path=None, name: str = "time") -> np.ndarray | None:
    """int64 ns (UTC) of an Arrow timestamp column of any unit and time zone; None when
    ``column`` is not a timestamp (numeric time is read by its mapping's unit).  A column
    without a zone holds wall-clock readings in ``zone`` (None: UTC)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    if not pa.types.is_timestamp(column.type):
        return None
    if column.null_count:
        raise ValueError("empty time stamps")
    # cast to ns keeps the instant (Arrow scales by the unit); the tz only changes how it is shown
    ns = pc.cast(column, pa.timestamp("ns", tz=column.type.tz))
    out = np.asarray(ns.cast(pa.int64()).to_numpy(zero_copy_only=False), dtype=np.int64)
    return out if column.type.tz else localize_ns(out, zone, path, name)


# ----------------------------------------------------------------------------- repeated stamps
def repeats(t: np.ndarray) -> np.ndarray:
    """Row indices whose stamp equals the row before's."""
    t = np.asarray(t)
    return np.flatnonzero(t[1:] == t[:-1]) + 1 if t.size > 1 else np.zeros(0, np.int64)


def collapse_repeats(path, name: str, t: np.ndarray, columns: dict, policy: str
                     ) -> tuple[np.ndarray, dict, int]:
    """Apply ``[time] duplicates`` to rows whose time stamp repeats the row before's.

    ``policy``: "error" (refuse, naming the time column ``name``, the count and the first
    data rows, and the remedy), "first"/"last" (keep that row of each repeat), "mean" (the
    mean of each column over the repeat, NaN cells left out), "keep" (change nothing:
    ``inspect``).  Returns (t, columns, number of rows that repeated a stamp).
    """
    t = np.asarray(t)
    rep = repeats(t)
    if rep.size == 0 or policy == "keep":
        return t, columns, int(rep.size)
    if policy == "error":
        rows = ", ".join(str(i + 1) for i in rep[:5].tolist()) + (" ..." if rep.size > 5 else "")
        raise HevvalInputError(path, f"time column '{name}' repeats {rep.size} stamp(s) (data rows {rows} "
                                     f"repeat the row before); say what to keep with [time] duplicates = "
                                     f"\"first\", \"last\" or \"mean\" in the mapping, or map a time column "
                                     f"without repeats")
    new = np.ones(t.size, dtype=bool)
    new[rep] = False  # first row of each run of equal stamps
    starts = np.flatnonzero(new)
    if policy == "first":
        keep = starts
    elif policy == "last":
        keep = np.append(starts[1:] - 1, t.size - 1)
    else:
        keep = None
    out = {}
    for k, v in columns.items():
        v = np.asarray(v, dtype=float)
        if keep is not None:
            out[k] = v[keep]
            continue
        ok = np.isfinite(v)
        sums = np.add.reduceat(np.where(ok, v, 0.0), starts)
        counts = np.add.reduceat(ok.astype(np.int64), starts)
        with np.errstate(invalid="ignore", divide="ignore"):
            out[k] = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
    return t[starts], out, int(rep.size)


def check_zone(path, name) -> str:
    """``name`` if it is an IANA time zone (``Europe/Berlin``, ``UTC``); otherwise a
    :class:`HevvalInputError` naming the nearest known zone."""
    import zoneinfo

    if not isinstance(name, str) or not name:
        raise HevvalInputError(path, f"[time] timezone: expected an IANA zone name such as 'Europe/Berlin', "
                                     f"got {name!r}"[:200])
    try:
        zoneinfo.ZoneInfo(name)
        return name
    except (zoneinfo.ZoneInfoNotFoundError, ValueError, OSError):
        pass
    from hevval.core.errors import excerpt
    from hevval.core.schema import nearest

    near = nearest(name, sorted(zoneinfo.available_timezones()))
    raise HevvalInputError(path, f"[time] timezone {excerpt(repr(name))} is not an IANA time zone"
                                 + (f" - did you mean '{near}'?" if near else ""))
