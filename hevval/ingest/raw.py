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
    """ISO 8601 UTC, lossless for a float POSIX time (``2023-01-11T17:41:55.063000000+00:00``):
    the shortest decimal that reads back to the same float (Python's ``repr``), padded to
    nine fraction digits, so a candump stamp ``.063`` stays ``.063000000`` and is not written
    as the float's binary expansion ``.062999964``.  :func:`parse_start` reads it back exactly."""
    import datetime as dt
    from decimal import Decimal

    exact = Decimal(repr(float(posix)))
    sec = int(exact.to_integral_value(rounding="ROUND_FLOOR"))
    frac = format(exact - sec, "f").partition(".")[2].rstrip("0")
    iso = dt.datetime.fromtimestamp(sec, dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%S")
    return f"{iso}.{frac.ljust(9, '0')}+00:00"


def parse_start(text: str) -> float:
    """Inverse of :func:`format_start`; also takes a bare POSIX number or any
    ``datetime.fromisoformat`` stamp.  The fraction is added in exact decimal arithmetic
    and rounded once to the nearest float.  Raises ValueError."""
    import datetime as dt
    from decimal import Decimal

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
    base = dt.datetime.fromisoformat(head + (tz.replace("Z", "+00:00") or "+00:00"))
    whole = int(base.timestamp())  # whole seconds: exact
    return float(Decimal(whole) + Decimal(f"0.{frac}"))


#: the column of absolute times (ISO 8601 UTC, ns) beside ``t`` in hevval's CSV files
TIME_COLUMN = "time_utc"


def start_ns(posix: float) -> int:
    """The start time as integer ns since the epoch, from its lossless text (:func:`format_start`)."""
    text = format_start(posix)
    import datetime as dt

    head, _, rest = text.partition(".")
    whole = int(dt.datetime.fromisoformat(head + "+00:00").timestamp())
    return whole * 10**9 + int(rest[:9])


def utc_column(t, start: float):
    """``start + t`` as ISO 8601 UTC stamps with 9 fraction digits (``2023-01-11T17:41:55.063000000Z``),
    in integer ns: what pandas, DuckDB and a spreadsheet read as a time, and what gives hevval
    its start time back (:func:`start_from_utc`)."""
    import numpy as np

    ns = start_ns(start) + np.round(np.asarray(t, float) * 1e9).astype(np.int64)
    return np.char.add(np.datetime_as_string(ns.astype("datetime64[ns]"), unit="ns"), "Z")


def start_from_utc(first_stamp: str, t0: float) -> float:
    """The float start time written by :func:`utc_column`, from its first stamp and first ``t``."""
    import numpy as np

    stamp = str(first_stamp).strip().removesuffix("Z")
    ns = int(np.datetime64(stamp, "ns").astype(np.int64)) - int(np.round(t0 * 1e9))
    sec, frac = divmod(ns, 10**9)
    from decimal import Decimal

    return float(Decimal(sec) + Decimal(frac) / Decimal(10**9))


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
    metadata ``hevval.start_time`` / a CSV column ``time_utc`` of every row's absolute time."""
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
            import csv

            with open(tmp, "w", encoding="utf-8", newline="") as f:
                # no comment line: pandas, DuckDB and spreadsheets read the first line as the header;
                # the absolute time of every row is in time_utc (when the start is known)
                w = csv.writer(f, lineterminator="\n")
                if start_time is not None:
                    w.writerow([LONG_COLUMNS[0], TIME_COLUMN, *LONG_COLUMNS[1:]])
                    utc = utc_column(t, start_time).tolist()
                    # repr-exact floats: the table reads back to the same numbers
                    w.writerows((repr(a), u, c, repr(b)) for a, u, c, b in zip(t.tolist(), utc, ch.tolist(), v.tolist()))
                else:
                    w.writerow(LONG_COLUMNS)
                    w.writerows((repr(a), c, repr(b)) for a, c, b in zip(t.tolist(), ch.tolist(), v.tolist()))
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
        header = f.readline() if first.startswith("# start_time=") else first  # before issue 20: a comment line
    cols = [c.strip() for c in header.strip().split(",")]
    if cols not in (list(LONG_COLUMNS), [LONG_COLUMNS[0], TIME_COLUMN, *LONG_COLUMNS[1:]]):
        return None
    start = None
    if first.startswith("# start_time="):
        try:
            start = parse_start(first.partition("=")[2])
        except ValueError:
            raise HevvalInputError(path, f"line 1: start time {first.partition('=')[2].strip()!r} is not a "
                                         "date-time or POSIX time") from None
    df = pd.read_csv(path, skiprows=1 if first.startswith("# start_time=") else 0, dtype={"channel": str, TIME_COLUMN: str})
    try:
        t = df["t"].to_numpy(float)
        if TIME_COLUMN in df and len(df):
            start = start_from_utc(df[TIME_COLUMN].iloc[0], float(t[0]))
        return from_long(t, df["channel"].to_numpy(object), df["value"].to_numpy(float), start, "csv-long")
    except ValueError as e:
        raise HevvalInputError(path, f"long table t,channel,value: {e}") from None
