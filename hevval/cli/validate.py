"""``hevval validate RUN``: the six subsystem checks, their fit metrics and gates."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from hevval.cli._common import EXIT_GATE_FAILED, EXIT_OK, guarded, output_option


def register(app: typer.Typer) -> None:
    app.command("validate")(validate)


@guarded
def validate(
    run: Path = typer.Argument(..., help="Bench log: .csv, .mcap, .parquet, CAN (.log/.asc/.blf/.trc) or .mf4."),
    mapping: Optional[Path] = typer.Option(None, "--mapping", "-m", help="Mapping TOML for a non-native layout."),
    dbc: Optional[list[Path]] = typer.Option(None, "--dbc", help="DBC file(s) for raw CAN logs (repeatable)."),
    vehicle: Optional[Path] = typer.Option(None, "--vehicle", help="Vehicle directory (default: the reference bus)."),
    gates: Optional[Path] = typer.Option(None, "--gates", help="Gate TOML, merged over the shipped defaults "
                                         "(datasets/gates/default.toml): its bounds replace theirs per check and metric."),
    gates_only: bool = typer.Option(False, "--gates-only", help="Apply the --gates file alone, without the defaults."),
    rate: float = typer.Option(20.0, "--rate", help="Common time base [Hz]."),
    checks: Optional[str] = typer.Option(None, "--checks", help="Run only these checks, comma-separated "
                                         "(e.g. battery_voltage,soc); the gates of the others are not evaluated."),
    soc0: Optional[str] = typer.Option(None, "--soc0", help="Initial SOC when the log has none: a value in "
                                       "[0, 1], or 'ocv' to invert the OCV table at the first voltage (eq. 8)."),
    json_out: Optional[Path] = output_option("--json", help="Write all metrics and verdicts as JSON."),
    traces: Optional[Path] = output_option("--traces", help="Write aligned series (.csv, .parquet or .mcap), "
                                           "with units."),
    foxglove_layout: Optional[Path] = output_option("--foxglove-layout", help="Write a Foxglove layout (.json): "
                                                    "measured vs simulated of each check, for --traces X.mcap."),
    html: Optional[Path] = output_option("--html", help="Write a self-contained HTML report (opens offline)."),
    rrd: Optional[Path] = output_option("--rrd", help="Write a Rerun recording (.rrd; open with `rerun FILE`)."),
    junit: Optional[Path] = output_option("--junit", help="Write JUnit XML: one test case per check and gate."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No table on the terminal."),
    verbose: bool = typer.Option(False, "--verbose", "-v", help="Also list each check's inputs and equations."),
) -> None:
    """Validate the subsystem models against a bench run; exit 1 if a gate fails."""
    from hevval.validation.pipeline import validate_file

    result = validate_file(run, mapping=mapping, dbc=dbc or None, vehicle_dir=vehicle, gates_path=gates, rate=rate,
                           checks=checks, soc0=soc0, gates_only=gates_only)
    from hevval.report import write_outputs

    write_outputs(result, json=json_out, traces=traces, html=html, rerun=rrd, junit=junit, foxglove=foxglove_layout)
    if not quiet:
        from hevval.report import terminal

        terminal.render(result, verbose=verbose)
    raise typer.Exit(EXIT_OK if result.passed else EXIT_GATE_FAILED)
