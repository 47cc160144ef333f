"""The aligned series behind every check: ``t`` plus ``<check>.experiment``,
``<check>.simulation`` for each check that ran, in SI units.  Parquet or CSV
by the file's extension.  The absolute time of ``t = 0``, when known, is the
first line ``# start_time=<POSIX s> (<ISO>)`` of a CSV and the key-value
metadata ``hevval.start_time`` of a Parquet file, as in hevval's run files.

Each check runs on its own window (the span of its own channels), so when the
checks' grids differ (a log whose channels start and end at different times)
every check has its own time column ``<check>.t`` instead of the shared ``t``
(times on the run's axis, t = 0 as above), and shorter columns end in empty
cells."""

from __future__ import annotations

import os
from pathlib import Path

from hevval.core.errors import HevvalInputError
from hevval.validation.result import OK, ValidationResult


def to_frame(result: ValidationResult):
    import pandas as pd

    import numpy as np

    ran = [c for c in result.checks if c.status == OK]
    times = [np.asarray(c.t if c.t is not None else result.t, dtype=float) for c in ran]
    shared = all(t.shape == times[0].shape and np.array_equal(t, times[0]) for t in times[1:]) if ran else True
    cols = {"t": times[0] if ran else result.t} if shared else {}
    for c, t in zip(ran, times):
        if not shared:
            cols[f"{c.name}.t"] = t
        cols[f"{c.name}.experiment"] = c.experiment
        cols[f"{c.name}.simulation"] = c.simulation
    n = max((v.size for v in cols.values()), default=0)
    return pd.DataFrame({k: np.concatenate([v, np.full(n - v.size, np.nan)]) if v.size < n else v
                         for k, v in cols.items()})


def check_path(path: str | os.PathLike) -> None:
    if Path(path).suffix.lower() not in (".csv", ".parquet"):
        raise HevvalInputError(path, "traces must be written as .csv or .parquet")


def write(result: ValidationResult, path: str | os.PathLike) -> None:
    from hevval.core.atomic import atomic_path

    path = Path(path)
    check_path(path)
    suffix = path.suffix.lower()
    df = to_frame(result)
    start = result.start_time
    with atomic_path(path) as tmp:
        if suffix == ".csv":
            from hevval.ingest.delimited import START_PREFIX
            from hevval.core.run import iso_time

            with open(tmp, "w", newline="") as f:
                if start is not None:
                    f.write(f"{START_PREFIX}{float(start)!r} ({iso_time(start)})\n")
                df.to_csv(f, index=False)
        else:
            import pyarrow as pa
            import pyarrow.parquet as pq

            from hevval.ingest.parquet import START_KEY

            table = pa.Table.from_pandas(df, preserve_index=False)
            if start is not None:
                table = table.replace_schema_metadata({**(table.schema.metadata or {}), START_KEY: repr(float(start)).encode()})
            pq.write_table(table, tmp)
