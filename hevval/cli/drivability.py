"""``hevval drivability RUN``: acceleration and jerk against the comfort limits (the paper's Fig. 17)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from hevval.cli._common import EXIT_OK, guarded, output_option


def register(app: typer.Typer) -> None:
    app.command("drivability")(drivability)


@guarded
def drivability(
    run: Path = typer.Argument(..., help="Bench log: .csv, .mcap, .parquet, CAN (.log/.asc/.blf/.trc) or .mf4."),
    mapping: Optional[Path] = typer.Option(None, "--mapping", "-m", help="Mapping TOML for a non-native layout."),
    dbc: Optional[list[Path]] = typer.Option(None, "--dbc", help="DBC file(s) for raw CAN logs (repeatable)."),
    rate: float = typer.Option(20.0, "--rate", help="Resampling rate [Hz]."),
    cutoff: float = typer.Option(4.0, "--cutoff", help="-3 dB point of the zero-phase low-pass [Hz]."),
    order: int = typer.Option(4, "--order", help="Butterworth order (of the single pass)."),
    accel_limit: float = typer.Option(1.5, "--accel-limit", help="Comfort limit on |acceleration| [m/s^2]."),
    jerk_limit: float = typer.Option(1.5, "--jerk-limit", help="Comfort limit on |jerk| [m/s^3]."),
    json_out: Optional[Path] = output_option("--json", help="Write the summary and events as JSON."),
    events: int = typer.Option(10, "--events", help="How many of the strongest events to list."),
) -> None:
    """Filtered acceleration and jerk of a run, their percentiles and the events beyond the comfort limits."""
    from hevval import ingest
    from hevval.validation.drivability_of_run import drivability_of_run

    r = ingest.read(run, mapping=mapping, dbc=dbc or None, rate=rate)
    d = drivability_of_run(r, rate=rate, cutoff=cutoff, order=order, accel_limit=accel_limit, jerk_limit=jerk_limit)
    if json_out is not None:
        import json

        from hevval.core.atomic import write_text
        from hevval.report.json_report import _clean

        doc = {"input": {"path": r.meta.source, "sha256": r.meta.sha256}, "drivability": d.as_dict()}
        write_text(json_out, json.dumps(_clean(doc), indent=2, allow_nan=False) + "\n")
    render(d, str(run), events)
    raise typer.Exit(EXIT_OK)


def render(d, source: str, n_events: int = 10, console=None) -> None:
    from rich.console import Console
    from rich.table import Table

    if console is None:
        console = Console()
        if not console.is_terminal:  # piped or in CI: keep rows whole
            console = Console(width=max(console.width, 130))
    table = Table(title=f"hevval drivability: {source}", caption=d.method, title_justify="left",
                  caption_justify="left")
    table.add_column("signal")
    for col in ("min", "p1", "p5", "p50", "p95", "p99", "max", "limit", "beyond limit"):
        table.add_column(col, justify="right")
    for name, unit, s in (("acceleration", "m/s²", d.acceleration_stats), ("jerk", "m/s³", d.jerk_stats)):
        table.add_row(f"{name} [{unit}]", f"{s.min:.3g}", *(f"{v:.3g}" for v in s.percentiles.values()),
                      f"{s.max:.3g}", f"±{s.limit:g}", f"{100 * s.share_beyond:.2f} %")
    console.print(table)
    n_acc = sum(e.kind == "acceleration" for e in d.events)
    console.print(f"{len(d.events)} events beyond the limits ({n_acc} acceleration, {len(d.events) - n_acc} jerk); "
                  f"{sum(e.shift for e in d.events)} during a gear shift, {sum(e.clutch for e in d.events)} "
                  f"during a clutch engagement")
    if d.events and n_events > 0:
        ev = Table(title=f"strongest {min(n_events, len(d.events))} events", title_justify="left")
        for col, just in (("kind", "left"), ("start s", "right"), ("end s", "right"), ("peak", "right"),
                          ("at s", "right"), ("shift", "left"), ("clutch", "left")):
            ev.add_column(col, justify=just)
        strongest = sorted(d.events, key=lambda e: -abs(e.peak) / e.limit)[:n_events]
        for e in sorted(strongest, key=lambda e: e.start):
            ev.add_row(e.kind, f"{e.start:.2f}", f"{e.end:.2f}", f"{e.peak:.3g}", f"{e.t_peak:.2f}",
                       "yes" if e.shift else "", "yes" if e.clutch else "")
        console.print(ev)
