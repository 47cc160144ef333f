"""``hevval compare A B``: Table-5 energy statistics and control-signal fits of two runs."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from hevval.cli._common import guarded, output_option


def register(app: typer.Typer) -> None:
    app.command("compare")(compare)


@guarded
def compare(
    a: Path = typer.Argument(..., help="Run under test (e.g. the simulation)."),
    b: Path = typer.Argument(..., help="Reference run (e.g. the bench)."),
    mapping_a: Optional[Path] = typer.Option(None, "--mapping-a", help="Mapping for run A."),
    mapping_b: Optional[Path] = typer.Option(None, "--mapping-b", help="Mapping for run B."),
    dbc: Optional[list[Path]] = typer.Option(None, "--dbc", help="DBC file(s) for raw CAN logs."),
    channel: Optional[list[str]] = typer.Option(None, "--channel", "-c", help="Also fit this channel (repeatable)."),
    rate: float = typer.Option(20.0, "--rate", help="Common time base [Hz]."),
    fuel_density: float = typer.Option(835.0, "--fuel-density", help="Fuel density [kg/m^3] (diesel 835)."),
    json_out: Optional[Path] = output_option("--json", help="Write the comparison as JSON."),
    html: Optional[Path] = output_option("--html", help="Write a self-contained HTML report (opens offline)."),
    rrd: Optional[Path] = output_option("--rrd", help="Write a Rerun recording (.rrd; open with `rerun FILE`)."),
) -> None:
    """Compare two runs of the same cycle: energies (Table 5) and control signals (Fig. 14)."""
    import json

    from hevval.core.atomic import write_text
    from hevval.validation.compare import compare_files, to_dict
    from hevval.report import compare_terminal, write_outputs

    result = compare_files(a, b, mapping_a=mapping_a, mapping_b=mapping_b, dbc=dbc or None,
                           channels=tuple(channel or ()), rate=rate, fuel_density=fuel_density)
    write_outputs(result, html=html, rerun=rrd)  # checks both suffixes before writing either
    if json_out is not None:
        write_text(json_out, json.dumps(to_dict(result), indent=2) + "\n")
    compare_terminal.render(result)
