"""Parquet logs: native layout (column ``t`` [s] plus canonical names), as
written by ``hevval ingest -o run.parquet``; other layouts through a mapping.

The time column is numeric (in the mapping's ``[time] unit``, default s) or an
Arrow timestamp of any unit (s, ms, us, ns) and time zone, read as integer
nanoseconds (:mod:`hevval.ingest.timebase`); its first stamp is then the start
time.  The file's key-value metadata ``hevval.start_time`` (POSIX s, written by
:func:`write`) gives the absolute time of ``t = 0`` of a numeric column."""

from __future__ import annotations

import os

import numpy as np

from hevval.core.errors import HevvalInputError
from hevval.ingest.mapping import Mapping
from hevval.ingest.raw import RawLog
from hevval.core.run import Run, Signal


def read_raw(path: str | os.PathLike, mapping: Mapping | None = None, duplicates: str | None = None,
             **_) -> RawLog:
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except Exception as e:  # pyarrow raises several types for a broken file
        raise HevvalInputError(path, f"not a readable Parquet file: {e}") from None
    kv = table.schema.metadata or {}
    if kv.get(b"hevval.layout") == b"long":  # the t,channel,value table of `hevval ingest --raw`
        from hevval.ingest.raw import START_KEY, from_long, parse_start

        start = kv.get(START_KEY.encode())
        return from_long(table["t"].to_numpy(), table["channel"].to_numpy(zero_copy_only=False),
                         table["value"].to_numpy(), None if start is None else parse_start(start.decode()),
                         "parquet-long")
    from hevval.ingest.mapping import closest_names
    from hevval.ingest.timebase import collapse_repeats

    time_col = (mapping.time_source if mapping else None) or "t"
    if time_col not in table.column_names:
        raise HevvalInputError(path, f"no time column '{time_col}' (columns: "
                                     f"{closest_names(time_col, table.column_names)})")
    t, start = _time(path, table, time_col, mapping)
    from hevval.ingest.delimited import _check_order

    _check_order(path, time_col, t)
    signals, units = {}, {}
    for field in table.schema:  # Arrow field metadata b"unit" (as other tools write it)
        meta = field.metadata or {}
        if b"unit" in meta:
            units[field.name] = meta[b"unit"].decode("utf-8", "replace")
    columns = {}
    for name in table.column_names:
        if name != time_col:
            try:
                columns[name] = table[name].to_numpy().astype(float)
            except (TypeError, ValueError):
                raise HevvalInputError(path, f"column '{name}' is not numeric") from None
    policy = duplicates or (mapping.time_duplicates if mapping else "error")
    t, columns, repeated = collapse_repeats(path, time_col, t, columns, policy)
    signals = {k: Signal(t, v) for k, v in columns.items()}
    extra = {"units": units} if units else {}
    if repeated:
        extra["time_repeats"] = {"column": time_col, "rows": repeated, "policy": policy}
    return RawLog(signals=signals, start_time=start, format="parquet", extra=extra)


START_KEY = b"hevval.start_time"


def _time(path, table, name: str, mapping: Mapping | None) -> tuple[np.ndarray, float | None]:
    """(t [s], POSIX time of t's origin or None) of the time column ``name``."""
    from hevval.ingest.mapping import TIME_UNITS
    from hevval.ingest.timebase import arrow_time_ns, seconds_from_ns

    col = table[name]
    try:
        ns = arrow_time_ns(col, mapping.time_zone if mapping else None, path, name)
    except ValueError as e:
        raise HevvalInputError(path, f"time column '{name}': {e}") from None
    if ns is not None:
        return seconds_from_ns(ns)
    unit = mapping.time_unit if mapping else "s"
    if unit == "datetime":
        raise HevvalInputError(path, f"time column '{name}' is {col.type}, not an Arrow timestamp")
    try:
        t = col.to_numpy().astype(float) * TIME_UNITS[unit]
    except (TypeError, ValueError):
        raise HevvalInputError(path, f"time column '{name}' is not numeric ({col.type})") from None
    meta = table.schema.metadata or {}
    start = None
    if START_KEY in meta:
        try:
            from hevval.ingest.raw import parse_start

            start = parse_start(meta[START_KEY].decode("utf-8", "replace"))
        except ValueError:
            raise HevvalInputError(path, f"metadata {START_KEY.decode()} is not a number: {meta[START_KEY]!r}") from None
    return t, start


def _column(values) -> "pyarrow.Array":
    """A float64 Arrow column over the array's own buffer (``pa.array`` would import pandas to
    ask whether it is a Series); NaN stays a NaN value, as ``pa.array`` keeps it."""
    import pyarrow as pa

    v = np.ascontiguousarray(values, dtype=np.float64)
    return pa.Array.from_buffers(pa.float64(), v.size, [None, pa.py_buffer(v)])


def write(run: Run, path: str | os.PathLike) -> None:
    """Write ``run`` in the native layout (float64 column ``t`` [s] plus canonical names), atomically.

    Each field carries its SI unit in the Arrow field metadata (``unit``: ``s`` for ``t``, the
    canonical table's for a canonical channel, the mapped unit for a custom one), as Arrow tools
    show it (``pyarrow.parquet.read_schema``) and :func:`read_raw` reads back (like other tools' files)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from hevval.core.atomic import atomic_path
    from hevval.ingest.mcap import run_units

    names = ["t", *run.names]
    units = {"t": "s", **run_units(run)}
    fields = [pa.field(n, pa.float64(), metadata={b"unit": units[n].encode()} if n in units else None)
              for n in names]
    table = pa.Table.from_arrays([_column(run.t), *(_column(run.data[n]) for n in run.names)],
                                 schema=pa.schema(fields))
    if run.meta.start_time is not None:  # absolute time of t = 0, read back by read_raw
        table = table.replace_schema_metadata({START_KEY: repr(float(run.meta.start_time)).encode()})
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)
