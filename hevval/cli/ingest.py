"""``hevval ingest LOG -o OUT``: convert a log once into the native layout (.mcap, .csv, .parquet),
or with ``--raw`` into the long table ``t, channel, value`` at the logged samples (.csv, .parquet)."""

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
        raw: bool = typer.Option(False, "--raw", help="Every mapped channel at its logged samples, no resampling: "
                                                      "a long table t, channel, value (.csv or .parquet); t [s] "
                                                      "since the log's start, the absolute start in the file."),
        mcap_encoding: str = typer.Option("cdr", "--mcap-encoding", help="Messages of an .mcap output: cdr (ROS 2 "
                                      "ros2msg + CDR, binary, what Foxglove decodes) or json."),
    ) -> None:
        """Read LOG into the canonical run (SI units, uniform time base) and write it to OUT."""
        from hevval import ingest
        from hevval.ingest.mcap import check_encoding

        check_encoding(mcap_encoding)
        # check the output type before the (possibly long) read
        if raw:
            from hevval.core.errors import HevvalInputError

            suffix = ingest._suffix(output)
            if suffix not in (".csv", ".parquet"):
                raise HevvalInputError(output, f"--raw writes .csv or .parquet, not '{suffix or '(none)'}'")
            from hevval.ingest import mapping as _mapping
            from hevval.ingest.raw import write_long

            got, m = ingest.read_raw(log, mapping, list(dbc) if dbc else None)
            signals = _mapping.apply(got, m, log)
            ingest.warn(log, got.extra)
            rows = write_long(signals, got.start_time, output)
            typer.echo(f"{output}: {len(signals)} channels, {rows} samples as logged (long table t, channel, value)")
            return
        ingest._module(ingest.WRITERS, output, "write")
        run = ingest.read(log, mapping=mapping, dbc=list(dbc) if dbc else None, rate=rate)  # warns on stderr
        ingest.write(run, output, mcap_encoding=mcap_encoding)
        typer.echo(f"{output}: {len(run.names)} channels, {len(run)} samples at {run.rate:.6g} Hz, "
                   f"{run.duration:.6g} s")
