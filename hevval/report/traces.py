"""The aligned series behind every check: ``t`` plus ``<check>.experiment``,
``<check>.simulation`` for each check that ran, in SI units.  Parquet, CSV or
MCAP by the file's extension.  The absolute time of ``t = 0``, when known, is in
the column ``time_utc`` of a CSV (each row's time, ISO 8601 UTC in ns, as in
hevval's run files) and the key-value metadata ``hevval.start_time`` of a
Parquet file.

Units: each Parquet field carries its unit in the field metadata (``unit``);
an MCAP file (for Foxglove: :mod:`hevval.report.foxglove` writes the layout
that overlays the two series of each check) is one ``/checks`` record a
sample, a nested message per check with ``experiment`` and ``simulation`` in
the check's unit, named in the ros2msg definition; log times are the start
time (0 when unknown) plus ``t``."""

from __future__ import annotations

import os
from pathlib import Path

from hevval.core.errors import HevvalInputError
from hevval.validation.result import OK, ValidationResult


def to_frame(result: ValidationResult):
    import pandas as pd

    cols = {"t": result.t}
    for c in result.checks:
        if c.status == OK:
            cols[f"{c.name}.experiment"] = c.experiment
            cols[f"{c.name}.simulation"] = c.simulation
    return pd.DataFrame(cols)


#: the topic of the traces in an MCAP file
TOPIC = "/checks"


def units(result: ValidationResult) -> dict[str, str]:
    """The unit of every column of :func:`to_frame`."""
    out = {"t": "s"}
    for c in result.checks:
        if c.status == OK:
            out[f"{c.name}.experiment"] = out[f"{c.name}.simulation"] = c.unit
    return out


def check_path(path: str | os.PathLike) -> None:
    if Path(path).suffix.lower() not in (".csv", ".parquet", ".mcap"):
        raise HevvalInputError(path, "traces must be written as .csv, .parquet or .mcap")


def _write_mcap(result: ValidationResult, path) -> None:
    from hevval.ingest.mcap import write_streams

    cols = {f"{c.name}.{part}": getattr(c, part) for c in result.checks if c.status == OK
            for part in ("experiment", "simulation")}
    write_streams(path, [(TOPIC, result.t, cols)], start_time=result.start_time, units=units(result),
                  prefixes={TOPIC: ""}, metadata={"hevval.traces": {"source": result.source or "",
                                                                    "sha256": result.sha256 or ""}})


def write(result: ValidationResult, path: str | os.PathLike) -> None:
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

            if start is not None:  # every row's absolute time, ISO 8601 UTC (ns): no comment line
                df.insert(1, TIME_COLUMN, utc_column(df["t"].to_numpy(), start))
            with open(tmp, "w", newline="") as f:
                df.to_csv(f, index=False)
        else:
            import pyarrow as pa
            import pyarrow.parquet as pq

            from hevval.ingest.parquet import START_KEY

            table = pa.Table.from_pandas(df, preserve_index=False)
            table = table.cast(pa.schema([f.with_metadata({b"unit": units(result)[f.name].encode()})
                                          for f in table.schema], metadata=table.schema.metadata))
            if start is not None:
                table = table.replace_schema_metadata({**(table.schema.metadata or {}), START_KEY: repr(float(start)).encode()})
            pq.write_table(table, tmp)
