"""``hevval ingest LOG -o OUT``: convert a log once into the native layout (.mcap, .csv, .parquet)."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from hevval.cli._common import guarded, output_option


def register(app: typer.Typer) -> None:
    @app.command("ingest")
    @guarded
    def ingest_cmd(
        log: Path = typer.Argument(..., help="Log file: .log/.asc/.blf/.trc, .mf4, .csv, .mcap, .parquet"),
        output: Path = output_option("-o", "--output", default=..., help="Output run: .mcap, .csv or .parquet"),
        dbc: Optional[List[Path]] = typer.Option(None, "--dbc", help="DBC file for raw CAN frames (repeatable)."),
        mapping: Optional[Path] = typer.Option(None, "--mapping", help="Mapping TOML: source names -> channels."),
        rate: float = typer.Option(20.0, "--rate", help="Rate of the canonical run's time base [Hz]."),
    ) -> None:
        """Read LOG into the canonical run (SI units, uniform time base) and write it to OUT."""
        from hevval import ingest

        # check the output type before the (possibly long) read
        ingest._module(ingest.WRITERS, output, "write")
        run = ingest.read(log, mapping=mapping, dbc=list(dbc) if dbc else None, rate=rate)
        ingest.write(run, output)
        typer.echo(f"{output}: {len(run.names)} channels, {len(run)} samples at {run.rate:.6g} Hz, "
                   f"{run.duration:.6g} s")
