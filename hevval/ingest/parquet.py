"""Parquet logs: native layout only (column ``t`` [s] plus canonical names), as
written by ``hevval ingest -o run.parquet``; other layouts through a mapping."""

from __future__ import annotations

import os

import numpy as np

from hevval.errors import HevvalInputError
from hevval.ingest.mapping import Mapping
from hevval.ingest.raw import RawLog
from hevval.run import Run, Signal


def read_raw(path: str | os.PathLike, mapping: Mapping | None = None, **_) -> RawLog:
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
    time_col = (mapping.time_source if mapping else None) or "t"
    if time_col not in table.column_names:
        raise HevvalInputError(path, f"no time column '{time_col}'")
    t = table[time_col].to_numpy().astype(float)
    signals, units = {}, {}
    for field in table.schema:  # Arrow field metadata b"unit" (as other tools write it)
        meta = field.metadata or {}
        if b"unit" in meta:
            units[field.name] = meta[b"unit"].decode("utf-8", "replace")
    for name in table.column_names:
        if name != time_col:
            try:
                signals[name] = Signal(t, table[name].to_numpy().astype(float))
            except (TypeError, ValueError):
                raise HevvalInputError(path, f"column '{name}' is not numeric") from None
    return RawLog(signals=signals, format="parquet", extra={"units": units} if units else {})


def write(run: Run, path: str | os.PathLike) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from hevval.atomic import atomic_path

    cols = {"t": run.t, **{n: np.asarray(run[n]) for n in run.names}}
    with atomic_path(path) as tmp:
        pq.write_table(pa.table(cols), tmp)
