"""Wall-clock time columns as integer nanoseconds, whatever the library's resolution.

pandas 2 parses date-times to nanoseconds, pandas 3 to the resolution the
strings need (s, ms or us), and Arrow stores timestamps in s, ms, us or ns.
Reading the integer behind any of them as nanoseconds is what turned a 600 s
log into 0.6 s.  Everything here goes through numpy's ``datetime64[ns]``
conversion, which scales by the source unit, so the result is the same
integer nanoseconds since 1970-01-01 UTC for every resolution.

Stamps without a time zone are taken as UTC (the offset of the lab's clock
is not in such a file; the absolute start time is then that clock's reading).
"""

from __future__ import annotations

import numpy as np

from hevval.core.errors import HevvalInputError


def _ns(values: np.ndarray) -> np.ndarray:
    """int64 ns since the epoch from a numpy datetime64 array of any unit."""
    return values.astype("datetime64[ns]").astype(np.int64)


def datetime_ns(values, path=None, name: str = "time") -> np.ndarray:
    """Date-time strings, pandas date-times or numpy datetime64 values -> int64 ns (UTC).

    A value that is not a date-time, or an empty stamp, is a
    :class:`HevvalInputError` naming ``path``, the column and the row.
    """
    import pandas as pd

    try:
        ts = pd.Series(pd.to_datetime(pd.Series(values), utc=True))
    except (ValueError, TypeError, OverflowError) as e:
        raise HevvalInputError(path, f"time column '{name}' is not a date-time: {e}") from None
    bad = ts.isna().to_numpy()
    if bad.any():
        i = int(np.argmax(bad))
        raise HevvalInputError(path, f"time column '{name}': empty or unreadable date-time at data row {i + 1}")
    # tz-aware UTC -> naive UTC datetime64[unit] -> ns
    return _ns(ts.dt.tz_localize(None).to_numpy())


def seconds_from_ns(ns: np.ndarray) -> tuple[np.ndarray, float]:
    """(t [s] from the first stamp, POSIX time [s] of that stamp).

    The difference is taken in integers, so ms or us stamps stay exact to the
    last digit before the one division to seconds.
    """
    ns = np.asarray(ns, dtype=np.int64)
    return (ns - ns[0]) / 1e9, int(ns[0]) / 1e9


def arrow_time_ns(column) -> np.ndarray | None:
    """int64 ns (UTC) of an Arrow timestamp column of any unit and time zone; None when
    ``column`` is not a timestamp (numeric time is read by its mapping's unit)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    if not pa.types.is_timestamp(column.type):
        return None
    if column.null_count:
        raise ValueError("empty time stamps")
    # cast to ns keeps the instant (Arrow scales by the unit); the tz only changes how it is shown
    ns = pc.cast(column, pa.timestamp("ns", tz=column.type.tz))
    return np.asarray(ns.cast(pa.int64()).to_numpy(zero_copy_only=False), dtype=np.int64)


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
