"""What a format reader returns before the mapping is applied."""

from __future__ import annotations

from dataclasses import dataclass, field

from hevval.core.run import Signal


@dataclass
class RawLog:
    """Signals under their *source* names, with timestamps in seconds from a
    log-wide origin; ``start_time`` is the POSIX time of that origin if known."""

    signals: dict[str, Signal]
    start_time: float | None = None
    format: str = ""
    extra: dict = field(default_factory=dict)


# ----------------------------------------------------------------------------- the long table of `ingest --raw`
#: the columns of a long table: time [s] since the log's start, channel name, value (SI)
LONG_COLUMNS = ("t", "channel", "value")
START_KEY = "hevval.start_time"  # Parquet key-value metadata; CSV: a first line "# start_time=..."


def format_start(posix: float) -> str:
    """ISO 8601 UTC with 9 fraction digits, lossless for a float POSIX time after 1973
    (``2023-01-11T17:41:55.000000000+00:00``)."""
    import datetime as dt
    import math

    sec = math.floor(posix)
    frac = posix - sec  # exact in binary floating point
    iso = dt.datetime.fromtimestamp(sec, dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%S")
    return f"{iso}.{round(frac * 1e9):09d}+00:00"


def parse_start(text: str) -> float:
    """Inverse of :func:`format_start`; also takes a bare POSIX number or any
    ``datetime.fromisoformat`` stamp.  Raises ValueError."""
    import datetime as dt

    text = text.strip()
    try:
        return float(text)
    except ValueError:
        pass
    head, dot, rest = text.partition(".")
    frac, tz = rest, ""
    for sep in ("+", "-", "Z"):
        if sep in rest:
            i = rest.index(sep)
            frac, tz = rest[:i], rest[i:]
            break
    if not dot or not frac.isdigit():
        return dt.datetime.fromisoformat(text.replace("Z", "+00:00")).timestamp()
    base = dt.datetime.fromisoformat(head + (tz.replace("Z", "+00:00") or "+00:00")).timestamp()
    return base + int(frac) / 10 ** len(frac)


def long_table(signals: dict[str, Signal]):
    """(t, channel, value) arrays of every signal at its own samples, in time
    order (equal times in the order of ``signals``)."""
    import numpy as np

    names = list(signals)
    t = np.concatenate([np.asarray(signals[n].t, float) for n in names] + [np.zeros(0)])
    v = np.concatenate([np.asarray(signals[n].v, float) for n in names] + [np.zeros(0)])
    code = np.concatenate([np.full(signals[n].t.size, i) for i, n in enumerate(names)] + [np.zeros(0, int)])
    o = np.lexsort((code, t))
    return t[o], np.array(names + [""], dtype=object)[code[o]], v[o]


def write_long(signals: dict[str, Signal], start_time: float | None, path) -> int:
    """Write the long table (:func:`long_table`) as ``.csv`` or ``.parquet``, atomically;
    returns the number of rows.  The start time goes into Parquet key-value
    metadata ``hevval.start_time`` / a first CSV line ``# start_time=...``."""
    from pathlib import Path

    from hevval.core.atomic import atomic_path

    t, ch, v = long_table(signals)
    suffix = Path(path).suffix.lower()
    with atomic_path(path) as tmp:
        if suffix == ".parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            meta = {b"hevval.layout": b"long"}
            if start_time is not None:
                meta[START_KEY.encode()] = format_start(start_time).encode()
            table = pa.table({"t": pa.array(t, pa.float64()),
                              "channel": pa.array(ch.tolist(), pa.string()).dictionary_encode(),
                              "value": pa.array(v, pa.float64())}).replace_schema_metadata(meta)
            pq.write_table(table, tmp)
        else:
            with open(tmp, "w", encoding="utf-8", newline="") as f:
                if start_time is not None:
                    f.write(f"# start_time={format_start(start_time)}\n")
                f.write(",".join(LONG_COLUMNS) + "\n")
                # repr-exact floats: the table reads back to the same numbers
                f.writelines(f"{a!r},{c},{b!r}\n" for a, c, b in zip(t.tolist(), ch.tolist(), v.tolist()))
    return int(t.size)


def from_long(t, channel, value, start_time: float | None, fmt: str) -> RawLog:
    """A :class:`RawLog` (one signal per channel) from the three columns of a long table."""
    import numpy as np

    t = np.asarray(t, dtype=float)
    value = np.asarray(value, dtype=float)
    channel = np.asarray(channel, dtype=object)
    signals = {}
    for name in dict.fromkeys(channel.tolist()):
        sel = channel == name
        signals[str(name)] = Signal(t[sel], value[sel])
    return RawLog(signals=signals, start_time=start_time, format=fmt, extra={"layout": "long"})


def read_long_csv(path) -> RawLog | None:
    """The long table of a CSV written by :func:`write_long`, or None when the
    file is not one (its header is not ``t,channel,value``)."""
    import pandas as pd

    from hevval.core.errors import HevvalInputError

    with open(path, encoding="utf-8", errors="replace") as f:
        first = f.readline()
        header = f.readline() if first.startswith("# start_time=") else first
    if [c.strip() for c in header.strip().split(",")] != list(LONG_COLUMNS):
        return None
    start = None
    if first.startswith("# start_time="):
        try:
            start = parse_start(first.partition("=")[2])
        except ValueError:
            raise HevvalInputError(path, f"line 1: start time {first.partition('=')[2].strip()!r} is not a "
                                         "date-time or POSIX time") from None
    df = pd.read_csv(path, skiprows=1 if start is not None else 0, dtype={"channel": str})
    try:
        return from_long(df["t"].to_numpy(float), df["channel"].to_numpy(object), df["value"].to_numpy(float),
                         start, "csv-long")
    except ValueError as e:
        raise HevvalInputError(path, f"long table t,channel,value: {e}") from None
