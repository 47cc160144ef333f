"""``hevval identify battery|roadload|fuel-meter``: fit subsystem models to bench
logs and write them as a vehicle directory (library: :mod:`hevval.identify`)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from hevval.cli._common import EXIT_OK, guarded, output_option

identify_app = typer.Typer(help="Fit subsystem models to bench logs; prove them on held-out runs.",
                           no_args_is_help=True)

_RUNS = typer.Argument(..., help="Training logs (any format hevval reads).")
_OUT = typer.Option(..., "-o", "--output", help="New vehicle directory to write (refused if it exists).")
_BASE = typer.Option(None, "--base", help="Vehicle directory to copy, with the identified sections replaced.")
_TEST = typer.Option(None, "--test", help="Held-out log to score (repeatable: --test A --test B).")
_MAP = typer.Option(None, "--mapping", "-m", help="Mapping TOML for a non-native layout.")
_JSON = output_option("--json", help="Write parameters and the train/test table as JSON.")
_HTML = output_option("--html", help="Write parameters and the train/test table as HTML.")
_FORCE = typer.Option(False, "--force", help="Replace an existing output directory.")
_RATE = typer.Option(20.0, "--rate", help="Common time base [Hz].")
_DBC = typer.Option(None, "--dbc", help="DBC file(s) for raw CAN logs (repeatable).")


def register(app: typer.Typer) -> None:
    app.add_typer(identify_app, name="identify")


def _finish(job, json_out, html_out) -> None:
    from hevval.identify.job import text_lines, write_html, write_json

    if json_out:
        write_json(job, json_out)
    if html_out:
        write_html(job, html_out)
    for line in text_lines(job):
        typer.echo(line)
    raise typer.Exit(EXIT_OK)


@identify_app.command("battery")
@guarded
def battery(
    runs: list[Path] = _RUNS, output: Path = _OUT,
    model: str = typer.Option("rc1", "--model", help="rint (eq. (8)-(11)), rc1 or rc2."),
    capacity_ah: Optional[float] = typer.Option(None, "--capacity-ah", help="Capacity [Ah] when the logs have no SOC."),
    eta: Optional[float] = typer.Option(None, "--coulombic-efficiency", help="eta_c of eq. (11) on charging "
                                        "current (default: --base's, else 1.0)."),
    soc_anchor: float = typer.Option(0.5, "--soc-anchor", help="Without a SOC channel: the SOC given to the "
                                                               "first run's start (only OCV per Ah is identified)."),
    base: Optional[Path] = _BASE, test: Optional[list[Path]] = _TEST, mapping: Optional[Path] = _MAP,
    json_out: Optional[Path] = _JSON, html_out: Optional[Path] = _HTML, force: bool = _FORCE, rate: float = _RATE,
    dbc: Optional[list[Path]] = _DBC,
) -> None:
    """OCV, resistances and RC branches of the pack from battery current and voltage."""
    from hevval.identify.job import identify_files

    job = identify_files("battery", runs, output, test or [], mapping=mapping, rate=rate, base=base, force=force, dbc=dbc,
                         model=model, capacity_ah=capacity_ah, soc_anchor=soc_anchor, coulombic_efficiency=eta)
    _finish(job, json_out, html_out)


@identify_app.command("roadload")
@guarded
def roadload(
    runs: list[Path] = _RUNS, output: Path = _OUT,
    mass_kg: Optional[float] = typer.Option(None, "--mass-kg", help="Vehicle mass [kg] (default: --base's)."),
    base: Optional[Path] = _BASE, test: Optional[list[Path]] = _TEST, mapping: Optional[Path] = _MAP,
    json_out: Optional[Path] = _JSON, html_out: Optional[Path] = _HTML, force: bool = _FORCE, rate: float = _RATE,
    dbc: Optional[list[Path]] = _DBC,
) -> None:
    """Road-load coefficients A, B, C (eq. (25)) from coast-down segments or measured traction."""
    from hevval.identify.job import identify_files

    job = identify_files("roadload", runs, output, test or [], mapping=mapping, rate=rate, base=base, force=force, dbc=dbc,
                         mass_kg=mass_kg)
    _finish(job, json_out, html_out)


@identify_app.command("fuel-meter")
@guarded
def fuel_meter(
    runs: list[Path] = _RUNS, output: Path = _OUT,
    base: Optional[Path] = _BASE, test: Optional[list[Path]] = _TEST, mapping: Optional[Path] = _MAP,
    json_out: Optional[Path] = _JSON, html_out: Optional[Path] = _HTML, force: bool = _FORCE, rate: float = _RATE,
    dbc: Optional[list[Path]] = _DBC,
) -> None:
    """Fuel meter lag and fuel-map scale from a bench run (needs --base for the engine maps)."""
    from hevval.identify.job import identify_files

    job = identify_files("fuel_meter", runs, output, test or [], mapping=mapping, rate=rate, base=base, force=force,
                         dbc=dbc)
    _finish(job, json_out, html_out)
