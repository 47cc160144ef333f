"""The aligned series behind every check: ``t`` plus ``<check>.experiment``,
``<check>.simulation`` for each check that ran, in SI units.  Parquet or CSV
by the file's extension."""

from __future__ import annotations

import os
from pathlib import Path

from hevval.errors import HevvalInputError
from hevval.result import OK, ValidationResult


def to_frame(result: ValidationResult):
    import pandas as pd

    cols = {"t": result.t}
    for c in result.checks:
        if c.status == OK:
            cols[f"{c.name}.experiment"] = c.experiment
            cols[f"{c.name}.simulation"] = c.simulation
    return pd.DataFrame(cols)


def check_path(path: str | os.PathLike) -> None:
    if Path(path).suffix.lower() not in (".csv", ".parquet"):
        raise HevvalInputError(path, "traces must be written as .csv or .parquet")


def write(result: ValidationResult, path: str | os.PathLike) -> None:
    from hevval.atomic import atomic_path

    path = Path(path)
    check_path(path)
    suffix = path.suffix.lower()
    df = to_frame(result)
    with atomic_path(path) as tmp:
        if suffix == ".csv":
            df.to_csv(tmp, index=False)
        else:
            df.to_parquet(tmp, index=False)
