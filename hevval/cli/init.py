"""``hevval init LOG -o MAPPING.toml``: scaffold a mapping from a log's names and units."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from hevval.cli._common import guarded, output_option


def register(app: typer.Typer) -> None:
    app.command("init")(init)


@guarded
def init(
    log: Path = typer.Argument(..., help="The log to map: .csv, .parquet, .mcap, .mf4 or a CAN log (with --dbc)."),
    output: Path = output_option("-o", "--output", default=..., help="The mapping to write (.toml); an "
                                 "existing file is refused."),
    dbc: Optional[list[Path]] = typer.Option(None, "--dbc", help="DBC file(s) of a raw CAN log (repeatable)."),
) -> None:
    """Scaffold a mapping: canonical channels guessed from the log's names and units, each with a comment."""
    from hevval.core.errors import HevvalInputError
    from hevval.scaffold.mapping_guess import checks_status, write_mapping

    if output.suffix.lower() != ".toml":
        raise HevvalInputError(output, "a mapping is written as .toml")
    sc = write_mapping(log, output, list(dbc) if dbc else None)
    typer.echo(f"wrote {output}: {len(sc.guesses)} channel(s) guessed from {len(sc.sources)} source(s) "
               "(check every guess: each has a comment)")
    for g in sc.guesses:
        typer.echo(f"  {g.channel:22} <- {g.source.name}  ({g.confidence:.2f}{', sign -1' if g.sign < 0 else ''})")
    runnable = [n + (" (with --soc0)" if soc0 else "") for n, need, soc0 in checks_status({g.channel for g in sc.guesses})
                if not need or soc0]
    typer.echo(f"checks it lets run: {', '.join(runnable) if runnable else 'none (the file lists what each needs)'}")
    typer.echo(f"next: hevval validate {log} --mapping {output}")
