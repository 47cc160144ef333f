"""CSV logs.

Native layout: a column ``t`` [s] and one column per canonical channel in SI
units (what :func:`write` produces).  Any other layout goes through a mapping
(:mod:`hevval.ingest.mapping`): its ``[time]`` section names the time column
and unit, or gives ``rate_hz`` for logs whose stamps are unusable.
"""

from __future__ import annotations

import os

import numpy as np

from hevval.errors import HevvalInputError
from hevval.ingest.mapping import Mapping, time_from_column
from hevval.ingest.raw import RawLog
from hevval.run import Run, Signal


def read_raw(path: str | os.PathLike, mapping: Mapping | None = None, **_) -> RawLog:
    import pandas as pd

    try:
        df = pd.read_csv(path, skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise HevvalInputError(path, "empty file (no header)") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as e:
        msg = str(e).strip().splitlines()[-1]
        raise HevvalInputError(path, f"not a readable CSV: {msg}") from None
    df.columns = [str(c).strip() for c in df.columns]
    if len(df) == 0:
        raise HevvalInputError(path, "no data rows")

    wanted = None if mapping is None else set(mapping.sources) | {
        c for c in df.columns if "." in c}  # canonical names pass through
    time_col = (mapping.time_source if mapping else None) or "t"
    rate = mapping.time_rate if mapping else None
    start = None
    if rate is not None:
        t = np.arange(len(df)) / rate
    else:
        if time_col not in df.columns:
            raise HevvalInputError(path, f"no time column '{time_col}' (columns: {', '.join(df.columns[:10])})")
        unit = mapping.time_unit if mapping else "s"
        col = df[time_col]
        if unit != "datetime":
            col = _numeric(path, time_col, col)
        t, start = time_from_column(col, unit, path)
    signals = {}
    for name in df.columns:
        if name == time_col or (wanted is not None and name not in wanted):
            continue
        v = _numeric(path, name, df[name])
        signals[name] = Signal(t, v)
    if len(df.columns) < 2:
        raise HevvalInputError(path, "no signal columns besides time")
    return RawLog(signals=signals, start_time=start, format="csv")


def _numeric(path, name, col) -> np.ndarray:
    import pandas as pd

    if pd.api.types.is_bool_dtype(col):
        return col.to_numpy(dtype=float)
    if not pd.api.types.is_numeric_dtype(col):
        conv = pd.to_numeric(col, errors="coerce")
        bad = conv.isna() & col.notna()
        if bad.any():
            i = int(np.argmax(bad.to_numpy()))
            raise HevvalInputError(path, f"column '{name}' is not numeric (data row {i + 1}: {col.iloc[i]!r})")
        col = conv
    return col.to_numpy(dtype=float)


def write(run: Run, path: str | os.PathLike) -> None:
    """Write ``run`` in the native CSV layout (``t`` plus canonical names, SI units), atomically.

    Floats in their shortest exact decimal form (the same numbers as the MCAP
    copy), NaN as an empty cell: the bytes pandas' ``to_csv`` writes, without
    pandas (:mod:`hevval.ingest._csvwrite`)."""
    from hevval.atomic import atomic_path
    from hevval.ingest._csvwrite import write_csv

    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        write_csv(f, ["t", *run.names], [run.t, *(run.data[n] for n in run.names)])
