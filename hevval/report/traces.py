"""The aligned series behind every check: ``t`` plus ``<check>.experiment``,
``<check>.simulation`` for each check that ran, in SI units.  Parquet, CSV or
MCAP by the file's extension.  The absolute time of ``t = 0``, when known, is in
the column ``time_utc`` of a CSV (each row's time, ISO 8601 UTC in ns, as in
hevval's run files) and the key-value metadata ``hevval.start_time`` of a
Parquet file.

Each check runs on its own window (the span of its own channels), so when the
checks' grids differ (a log whose channels start and end at different times)
every check has its own time column ``<check>.t`` instead of the shared ``t``
(times on the run's axis, t = 0 as above; in a CSV ``<check>.time_utc`` beside
it), and shorter columns end in empty cells.

Units: each Parquet field carries its unit in the field metadata (``unit``).  An MCAP
file (for Foxglove: :mod:`hevval.report.foxglove` writes the layout that overlays the two
series of each check) has one topic per check, ``/checks/<check>``, a record a sample on
the check's own time axis with ``experiment`` and ``simulation`` in the check's unit (named
in the ros2msg definition); log times are the start time (0 when unknown) plus ``t``."""

from __future__ import annotations

import os
from pathlib import Path

from hevval.core.errors import HevvalInputError
from hevval.validation.result import OK, ValidationResult


def to_frame(result: ValidationResult):
    import numpy as np
    import pandas as pd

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


#: the topic of a check's traces in an MCAP file is ``TOPIC/<check>``
TOPIC = "/checks"


def units(result: ValidationResult) -> dict[str, str]:
    """The unit of every column :func:`to_frame` can hold (times in s)."""
    out = {"t": "s"}
    for c in result.checks:
        if c.status == OK:
            out[f"{c.name}.t"] = "s"
            out[f"{c.name}.experiment"] = out[f"{c.name}.simulation"] = c.unit
    return out


def check_path(path: str | os.PathLike) -> None:
    if Path(path).suffix.lower() not in (".csv", ".parquet", ".mcap"):
        raise HevvalInputError(path, "traces must be written as .csv, .parquet or .mcap")


def _write_mcap(result: ValidationResult, path) -> None:
    import numpy as np

    from hevval.ingest.mcap import write_streams

    streams, prefixes, unit = [], {}, units(result)
    for c in result.checks:
        if c.status != OK:
            continue
        topic = f"{TOPIC}/{c.name}"
        t = np.asarray(c.t if c.t is not None else result.t, dtype=float)
        streams.append((topic, t, {"experiment": c.experiment, "simulation": c.simulation}))
        prefixes[topic] = c.name
    write_streams(path, streams, start_time=result.start_time, units=unit, prefixes=prefixes,
                  metadata={"hevval.traces": {"source": result.source or "", "sha256": result.sha256 or ""}})


def write(result: ValidationResult, path: str | os.PathLike) -> None:
    import numpy as np

    from hevval.core.atomic import atomic_path

    path = Path(path)
    check_path(path)
    suffix = path.suffix.lower()
    if suffix == ".mcap":
        _write_mcap(result, path)
        return
    df = to_frame(result)
    start = result.start_time
    with atomic_path(path) as tmp:
        if suffix == ".csv":
            from hevval.ingest.raw import TIME_COLUMN, utc_column

            if start is not None and "t" in df:  # every row's absolute time, ISO 8601 UTC (ns): no comment line
                df.insert(1, TIME_COLUMN, utc_column(df["t"].to_numpy(), start))
            elif start is not None:  # each check's own time axis
                for col in [c for c in df.columns if c.endswith(".t")]:
                    t = df[col].to_numpy()
                    stamps = np.full(t.size, "", dtype=object)
                    ok = np.isfinite(t)
                    stamps[ok] = utc_column(t[ok], start)
                    df.insert(df.columns.get_loc(col) + 1, col[:-2] + "." + TIME_COLUMN, stamps)
            with open(tmp, "w", newline="") as f:
                df.to_csv(f, index=False)
        else:
            import pyarrow as pa
            import pyarrow.parquet as pq

            from hevval.ingest.parquet import START_KEY

            table = pa.Table.from_pandas(df, preserve_index=False)
            unit = units(result)
            table = table.cast(pa.schema([f.with_metadata({b"unit": unit[f.name].encode()}) if f.name in unit else f
                                          for f in table.schema], metadata=table.schema.metadata))
            if start is not None:
                table = table.replace_schema_metadata({**(table.schema.metadata or {}), START_KEY: repr(float(start)).encode()})
            pq.write_table(table, tmp)
