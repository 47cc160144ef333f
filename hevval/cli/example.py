"""``hevval example [DIR]``: the bench sample, its CAN log and mapping, and a README, into DIR."""

from __future__ import annotations

from pathlib import Path

import typer

from hevval.cli._common import guarded


def register(app: typer.Typer) -> None:
    app.command("example")(example)


@guarded
def example(
    folder: Path = typer.Argument(Path("hevval-example"), help="Folder to write into (created if missing; "
                                  "its parent must exist). Nothing in it is replaced."),
) -> None:
    """Write the bench sample to try hevval on: then `cd DIR && hevval validate ctcbc_bench.mcap`."""
    from hevval.scaffold.example import write_example

    for p in write_example(folder):
        typer.echo(f"wrote {p}")
    typer.echo(f"next: cd {folder} && hevval validate ctcbc_bench.mcap")
