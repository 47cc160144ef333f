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
    time_col = (mapping.time_source if mapping else None) or "t"
    if time_col not in table.column_names:
        raise HevvalInputError(path, f"no time column '{time_col}'")
    t = table[time_col].to_numpy().astype(float)
    signals = {}
    for name in table.column_names:
        if name != time_col:
            try:
                signals[name] = Signal(t, table[name].to_numpy().astype(float))
            except (TypeError, ValueError):
                raise HevvalInputError(path, f"column '{name}' is not numeric") from None
    return RawLog(signals=signals, format="parquet")


def _column(values) -> "pyarrow.Array":
    """A float64 Arrow column over the array's own buffer (``pa.array`` would import pandas to
    ask whether it is a Series); NaN stays a NaN value, as ``pa.array`` keeps it."""
    import pyarrow as pa

    v = np.ascontiguousarray(values, dtype=np.float64)
    return pa.Array.from_buffers(pa.float64(), v.size, [None, pa.py_buffer(v)])


def write(run: Run, path: str | os.PathLike) -> None:
    """Write ``run`` in the native layout (float64 column ``t`` [s] plus canonical names), atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from hevval.atomic import atomic_path

    names = ["t", *run.names]
    table = pa.Table.from_arrays([_column(run.t), *(_column(run.data[n]) for n in run.names)], names=names)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)
