"""CSV logs.

Native layout: a column ``t`` [s], a column ``time_utc`` of each row's
absolute time (ISO 8601 UTC with nine fraction digits, when the start is known)
and one column per canonical channel in SI units (what :func:`write`
produces).  The header is the first line, so ``pandas.read_csv(path)``, DuckDB
and a spreadsheet read the file as it is; hevval reads its start time back
exactly from the first row's ``time_utc`` (files of before, with a first line
``# start_time=<POSIX s>``, are still read).  Any other layout goes through a mapping
(:mod:`hevval.ingest.mapping`): its ``[time]`` section names the time column
and unit, or gives ``rate_hz`` for logs whose stamps are unusable.
"""

from __future__ import annotations

import os

import numpy as np

from hevval.core.errors import HevvalInputError, excerpt
from hevval.ingest.mapping import Mapping, time_from_column
from hevval.ingest.raw import RawLog
from hevval.core.run import Run, Signal


def read_raw(path: str | os.PathLike, mapping: Mapping | None = None, duplicates: str | None = None,
             **_) -> RawLog:
    """The CSV's columns as signals on its time column (see the module text); ``duplicates``
    overrides the mapping's ``[time] duplicates`` ("keep": ``inspect`` counts repeats)."""
    import pandas as pd

    from hevval.ingest.raw import read_long_csv

    long = read_long_csv(path)  # the t,channel,value table of `hevval ingest --raw`
    if long is not None:
        return long
    start_line = _start_time_line(path)
    _check_lines(path)
    try:
        df = _read_columns(path, skiprows=1 if start_line is not None else 0)
    except pd.errors.EmptyDataError:
        raise HevvalInputError(path, "empty file (no header)") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as e:
        msg = str(e).strip().splitlines()[-1]
        raise HevvalInputError(path, f"not a readable CSV: {excerpt(msg, 200)}") from None
    if len(df) == 0:
        raise HevvalInputError(path, "no data rows")

    from hevval.ingest.mapping import closest_names
    from hevval.ingest.timebase import collapse_repeats

    wanted = None if mapping is None else set(mapping.sources) | {
        c for c in df.columns if "." in c}  # canonical names pass through
    time_col = (mapping.time_source if mapping else None) or "t"
    rate = mapping.time_rate if mapping else None
    start = start_line
    if rate is not None:
        t = np.arange(len(df)) / rate
    else:
        if time_col not in df.columns:
            raise HevvalInputError(path, f"no time column '{time_col}' (columns: {closest_names(time_col, df.columns)})")
        unit = mapping.time_unit if mapping else "s"
        col = df[time_col]
        if unit != "datetime":
            col = _numeric(path, time_col, col)
        t, start_of_column = time_from_column(col, unit, path, mapping.time_zone if mapping else None)
        start = start_of_column if start_of_column is not None else start
        _check_order(path, time_col, t)
    columns = {}
    for name in df.columns:
        if name == time_col or (wanted is not None and name not in wanted) or (
                name == "time_utc" and time_col != "time_utc" and rate is None):
            continue
        columns[name] = _numeric(path, name, df[name])
    if len(df.columns) < 2:
        raise HevvalInputError(path, "no signal columns besides time")
    from hevval.ingest.raw import TIME_COLUMN, start_from_utc

    if rate is None and time_col != TIME_COLUMN and TIME_COLUMN in df.columns and len(df):
        # hevval's own CSV: every row's absolute time beside t; the start time is exact from the first
        columns.pop(TIME_COLUMN, None)
        if start is None or start_line is not None:
            try:
                start = start_from_utc(df[TIME_COLUMN].iloc[0], float(t[0]))
            except (ValueError, TypeError):
                raise HevvalInputError(path, f"column '{TIME_COLUMN}': {excerpt(repr(df[TIME_COLUMN].iloc[0]))} "
                                             "is not an ISO 8601 time") from None
    policy = duplicates or (mapping.time_duplicates if mapping else "error")
    t, columns, repeated = collapse_repeats(path, time_col, t, columns, policy) if rate is None else (t, columns, 0)
    extra = {"columns": [c for c in df.columns if c != time_col]}
    if repeated:
        extra["time_repeats"] = {"column": time_col, "rows": repeated, "policy": policy}
    return RawLog(signals={k: Signal(t, v) for k, v in columns.items()}, start_time=start, format="csv",
                  extra=extra)


def _check_order(path, name: str, t: np.ndarray) -> None:
    """A time column that steps back is refused naming the column and the row (repeats are
    :func:`hevval.ingest.timebase.collapse_repeats`'s)."""
    back = np.flatnonzero(np.diff(t) < 0)
    if back.size:
        i = int(back[0]) + 1
        raise HevvalInputError(path, f"time column '{name}' steps back at data row {i + 1} "
                                     f"({t[i - 1]:.6g} s -> {t[i]:.6g} s; {back.size} step(s) back in all): "
                                     "rows out of time order, or a clock reset")


START_PREFIX = "# start_time="


def _start_time_line(path) -> float | None:
    """The POSIX time of the first line ``# start_time=<s> ...``, or None (a bounded read)."""
    import gzip

    opener = gzip.open if str(path).lower().endswith(".gz") else open
    try:
        with opener(path, "rt", encoding="utf-8", errors="replace") as f:
            first = f.readline(256)
    except (OSError, EOFError):
        return None  # pandas reports what is wrong with the file
    if not first.startswith(START_PREFIX):
        return None
    from hevval.ingest.raw import parse_start  # the one start-time syntax: POSIX seconds or ISO 8601

    text = first[len(START_PREFIX):].split()[0] if first[len(START_PREFIX):].split() else ""
    try:
        value = parse_start(text)
    except ValueError:
        raise HevvalInputError(path, f"first line: start_time must be POSIX seconds or ISO 8601, "
                                     f"got {text[:40]!r}") from None
    if not np.isfinite(value):
        raise HevvalInputError(path, f"first line: start_time must be finite, got {text!r}")
    return value


class _Columns(dict):
    """Column name -> pandas Series, the part of a DataFrame the reader uses (a
    DataFrame would copy all float columns into one block: twice the memory)."""

    def __init__(self, cols: dict, rows: int):
        super().__init__(cols)
        self.rows = rows

    @property
    def columns(self) -> list:
        return list(self)

    def __len__(self) -> int:
        return self.rows


_CHUNK_ROWS = 1 << 20


def _read_columns(path, skiprows: int = 0) -> _Columns:
    """The CSV's columns, parsed in blocks of rows and joined one column at a time, so
    the peak is about the decoded data plus one column and one block of text."""
    import pandas as pd

    parts: dict = {}
    with pd.read_csv(path, skipinitialspace=True, chunksize=_CHUNK_ROWS, skiprows=skiprows) as reader:
        for chunk in reader:
            for name in chunk.columns:
                parts.setdefault(name, []).append(chunk[name])
            del chunk
    cols, rows = {}, 0
    for name in list(parts):
        pieces = parts.pop(name)
        col = pieces[0] if len(pieces) == 1 else pd.concat(pieces, ignore_index=True)
        del pieces
        cols[str(name).strip()] = col
        rows = len(col)
    if not cols:
        raise pd.errors.EmptyDataError("no columns")
    return _Columns(cols, rows)


def _check_lines(path) -> None:
    """Refuse a line longer than :data:`hevval.core.limits.MAX_LINE` before parsing
    (pandas would hold and tokenize a 100 MB line whole); one pass in 4 MiB blocks."""
    from hevval.core.limits import MAX_LINE

    cap = int(MAX_LINE.value)
    run, line = 0, 1  # bytes since the last newline, line number of that run
    with open(path, "rb") as f:
        while block := f.read(1 << 22):
            nl = np.flatnonzero(np.frombuffer(block, dtype=np.uint8) == 10)
            if nl.size == 0:
                run += len(block)
            else:
                first = run + int(nl[0])
                longest = max(first, int(np.diff(nl).max()) - 1 if nl.size > 1 else 0)
                if longest > cap:
                    k = 0 if first > cap else int(np.argmax(np.diff(nl) - 1 > cap)) + 1
                    MAX_LINE.check(path, first if k == 0 else longest, f"line {line + k}")
                line += nl.size
                run = len(block) - int(nl[-1]) - 1
            if run > cap:
                MAX_LINE.check(path, run, f"line {line} (at least)")


def _numeric(path, name, col) -> np.ndarray:
    import pandas as pd

    if pd.api.types.is_bool_dtype(col):
        return col.to_numpy(dtype=float)
    if not pd.api.types.is_numeric_dtype(col):
        conv = pd.to_numeric(col, errors="coerce")
        bad = conv.isna() & col.notna()
        if bad.any():
            i = int(np.argmax(bad.to_numpy()))
            raise HevvalInputError(path, f"column '{name}' is not numeric "
                                         f"(data row {i + 1}: {excerpt(repr(col.iloc[i]))})")
        col = conv
    return col.to_numpy(dtype=float)


def write(run: Run, path: str | os.PathLike) -> None:
    """Write ``run`` in the native CSV layout (``t``, ``time_utc``, canonical names, SI units), atomically.

    Floats in their shortest exact decimal form (the same numbers as the MCAP
    copy), NaN as an empty cell: the bytes pandas' ``to_csv`` writes, without
    pandas (:mod:`hevval.ingest._csvwrite`).  When the run knows the absolute
    time of its t = 0, the column ``time_utc`` holds each row's time as ISO 8601
    UTC in ns (read back exactly by :func:`read_raw`); the first line is the header."""
    from hevval.core.atomic import atomic_path
    from hevval.ingest._csvwrite import write_csv
    from hevval.ingest.raw import TIME_COLUMN, utc_column

    text = None if run.meta.start_time is None else (TIME_COLUMN, utc_column(run.t, run.meta.start_time))
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        write_csv(f, ["t", *run.names], [run.t, *(run.data[n] for n in run.names)], text)
