"""``hevval campaign validate|simulate|report``: many runs at once, one results table."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import typer

from hevval.cli._common import EXIT_BUG, EXIT_GATE_FAILED, EXIT_OK, guarded, output_option

campaign_app = typer.Typer(help="Validate many runs (or simulate a parameter sweep) into one results table.",
                           no_args_is_help=True)


def register(app: typer.Typer) -> None:
    app.add_typer(campaign_app, name="campaign")


def _progress(label: str):
    """A rich progress bar on stderr (runs done, failed, rate); a no-op callback when not a terminal."""
    if not sys.stderr.isatty():
        return None, None
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    bar = Progress(TextColumn(label), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[failed]} failed"),
                   TextColumn("{task.fields[rate]}"), TimeElapsedColumn(), console=Console(stderr=True),
                   transient=True)
    task = bar.add_task(label, total=None, failed=0, rate="")

    def update(done, failed, total):
        elapsed = bar.tasks[0].elapsed or 1e-9
        bar.update(task, completed=done, total=total, failed=failed, rate=f"{done / elapsed:.2f} runs/s")

    return bar, update


def _run_with_progress(label, fn):
    bar, update = _progress(label)
    if bar is None:
        return fn(None)
    with bar:
        return fn(update)


@campaign_app.command("validate")
@guarded
def validate_cmd(
    runs: list[str] = typer.Argument(..., help="Runs: files or glob patterns ('bench/**/*.mcap'; quote them)."),
    output: Path = typer.Option(..., "-o", "--output", help="Results folder (a Parquet dataset; appended to)."),
    mapping: Optional[Path] = typer.Option(None, "--mapping", "-m", help="Mapping TOML for a non-native layout."),
    dbc: Optional[list[Path]] = typer.Option(None, "--dbc", help="DBC file(s) for raw CAN logs (repeatable)."),
    vehicle: Optional[Path] = typer.Option(None, "--vehicle", help="Vehicle directory (default: the reference bus)."),
    gates: Optional[Path] = typer.Option(None, "--gates", help="Gate TOML, merged over the shipped defaults."),
    gates_only: bool = typer.Option(False, "--gates-only", help="Apply the --gates file alone, without the defaults."),
    checks: Optional[str] = typer.Option(None, "--checks", help="Comma-separated checks to run (default: all)."),
    soc0: Optional[str] = typer.Option(None, "--soc0", help="Initial SOC: a number 0..1, or 'ocv' (from the "
                                                           "first sample's voltage), for logs without a SOC channel."),
    rate: float = typer.Option(20.0, "--rate", help="Common time base [Hz]."),
    workers: Optional[int] = typer.Option(None, "--workers", min=1, help="Worker processes (default: one per core)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler",
                                            help="Dask scheduler address (tcp://host:8786) or 'local'."),
    html: Optional[Path] = output_option("--html", help="Write the campaign report (HTML)."),
    reports: Optional[Path] = typer.Option(None, "--reports",
                                           help="Folder for the worst runs' own HTML reports, linked from --html."),
    junit: Optional[Path] = output_option("--junit", help="Write JUnit XML: a suite per run, a case per gate."),
    force: bool = typer.Option(False, "--force", help="Redo runs already in the folder; accept another version's folder."),
) -> None:
    """Validate every run into one results table; exit 1 if any gate failed or any run could not be read."""
    from hevval.campaign import orchestrate, report, results
    from hevval.campaign.settings import ValidateSettings

    sel = None if checks is None else tuple(c.strip() for c in checks.split(",") if c.strip())
    settings = ValidateSettings(mapping=mapping and str(mapping), dbc=tuple(str(d) for d in dbc or ()),
                                vehicle=vehicle and str(vehicle), gates=gates and str(gates), rate=rate, checks=sel,
                                soc0=soc0, gates_only=gates_only)
    if reports is not None and html is None:
        from hevval.core.errors import HevvalInputError

        raise HevvalInputError(reports, "--reports needs --html (the campaign report links to them)")
    try:
        s = _run_with_progress("validating", lambda cb: orchestrate.validate_campaign(
            runs, settings, output, workers=workers, scheduler=scheduler, force=force, progress=cb))
    except KeyboardInterrupt:
        print(f"interrupted: the runs finished so far are in {output}; run the same command to continue",
              file=sys.stderr)
        raise typer.Exit(130) from None
    df = results.read_results(output, kind="validate")
    links = None
    if reports is not None:
        links = _write_run_reports(df, settings, reports, html)
    if html is not None:  # one page: self-contained
        report.write_html(df, html, title=f"hevval campaign: {output}", reports=links)
    if junit is not None:
        report.write_junit(df, junit)
    print(f"campaign {s.campaign_id}: {s.total} runs, {s.skipped} already done, {len(s.passed)} passed, "
          f"{len(s.failed)} failed a gate, {len(s.unreadable)} could not be read ({s.wall_s:.1f} s) -> {output}")
    for run in s.failed[:20]:
        print(f"  failed: {run}")
    for run, msg in s.unreadable[:20]:
        print(f"  unreadable: {msg}")
    if s.bugs:
        # the campaign went on, but a bug in hevval is exit 3 whatever the gates say
        print(f"hevval hit a bug on {len(s.bugs)} run(s), first: {s.bugs[0][1]} - please report", file=sys.stderr)
        raise typer.Exit(EXIT_BUG)
    raise typer.Exit(EXIT_OK if s.ok else EXIT_GATE_FAILED)


def _write_run_reports(df, settings, folder: Path, html: Path) -> dict[str, str]:
    """Each worst run validated again and written as its own HTML report; links relative to ``html``."""
    import os

    from hevval.campaign.job import _loaded
    from hevval.campaign.report import latest, worst_runs
    from hevval import ingest
    from hevval.report import html_report as H
    from hevval.validation.pipeline import validate

    s = settings.resolved()
    vehicle, gates, checks, soc0 = _loaded(s)
    folder.mkdir(exist_ok=True)
    shared = H.shared_plotly(folder)  # one plotly.js for every report in the folder
    links = {}
    for i, (run, nfail, _) in enumerate(worst_runs(latest(df))):
        if nfail < 0:
            continue  # unreadable: there is no report to write
        r = ingest.read(run, mapping=s.mapping, dbc=list(s.dbc) or None, rate=s.rate)
        out = folder / f"{i:03d}-{Path(run).stem}.html"
        H.write(validate(r, vehicle, gates, checks=checks, soc0=soc0), out, plotly=shared)
        links[run] = os.path.relpath(out, Path(html).resolve().parent if Path(html).is_absolute() else Path(html).parent)
    return links


@campaign_app.command("simulate")
@guarded
def simulate_cmd(
    sweep: Path = typer.Option(..., "--sweep", help="Sweep TOML: cycles and a [grid] of vehicle.toml keys."),
    output: Path = typer.Option(..., "-o", "--output", help="Results folder (a Parquet dataset; appended to)."),
    vehicle: Optional[Path] = typer.Option(None, "--vehicle", help="Base vehicle directory (overrides the sweep file's)."),
    workers: Optional[int] = typer.Option(None, "--workers", min=1, help="Worker processes (default: one per core)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask scheduler address or 'local'."),
    force: bool = typer.Option(False, "--force", help="Redo variants already in the folder."),
) -> None:
    """Simulate every variant of a parameter grid on every cycle; one row per variant and cycle."""
    from hevval.campaign import orchestrate

    try:
        s = _run_with_progress("simulating", lambda cb: orchestrate.simulate_campaign(
            sweep, output, vehicle=vehicle, workers=workers, scheduler=scheduler, force=force, progress=cb))
    except KeyboardInterrupt:
        print(f"interrupted: the variants finished so far are in {output}", file=sys.stderr)
        raise typer.Exit(130) from None
    print(f"sweep {s.campaign_id}: {s.total} simulations, {s.skipped} already done, {s.done - len(s.refused)} ran, "
          f"{len(s.refused)} refused ({s.wall_s:.1f} s) -> {output}")
    for what, why in s.refused[:20]:
        print(f"  refused: {what}: {why}")
    if s.bugs:
        print(f"hevval hit a bug on {len(s.bugs)} simulation(s), first: {s.bugs[0][1]} - please report", file=sys.stderr)
        raise typer.Exit(EXIT_BUG)
    raise typer.Exit(EXIT_OK if s.ok else EXIT_GATE_FAILED)


@campaign_app.command("report")
@guarded
def report_cmd(
    folder: Path = typer.Argument(..., help="Results folder written by `hevval campaign validate`."),
    html: Optional[Path] = output_option("--html", help="Write the trend report (HTML)."),
    junit: Optional[Path] = output_option("--junit", help="Write JUnit XML."),
    since: Optional[str] = typer.Option(None, "--since", help="Only runs that started on or after this ISO date."),
    group_by: Optional[str] = typer.Option(None, "--group-by", help="Columns to colour trends by, e.g. vehicle,cycle."),
) -> None:
    """Summarise a results folder: runs passed and failed per check; exit 1 if any failed."""
    from hevval.campaign import report, results

    df = report.latest(results.read_results(folder, kind="validate"), since)
    keys = None if group_by is None else [k.strip() for k in group_by.split(",") if k.strip()]
    if keys:
        from hevval.campaign.job import COLUMNS
        from hevval.core.errors import HevvalInputError

        bad = [k for k in keys if k not in COLUMNS]
        if bad:
            raise HevvalInputError(None, f"--group-by: unknown column(s) {', '.join(bad)} (known: {', '.join(COLUMNS)})")
    if html is not None:
        report.write_html(df, html, title=f"hevval campaign: {folder}", group_by=keys)
    if junit is not None:
        report.write_junit(df, junit)
    st = report.states(df)
    verdict = report.run_states(df)  # the verdicts validate stored, not recomputed
    n_err = sum(1 for v in verdict.values() if v == report.ERROR)
    n_fail = sum(1 for v in verdict.values() if v == report.FAIL)
    print(f"{len(st)} runs: {len(st) - n_fail - n_err} passed, {n_fail} failed a gate, {n_err} could not be read")
    for run, why in sorted(report.nothing_validated(df).items())[:20]:
        print(f"  {run}: {why}")
    checks = sorted({c for r in st.values() for c in r if c != "*"})
    for c in checks:
        vals = [r.get(c) for r in st.values() if "*" not in r]
        print(f"  {c:18s} {vals.count(report.PASS):5d} pass {vals.count(report.FAIL):5d} fail "
              f"{vals.count(report.SKIPPED):5d} skipped")
    raise typer.Exit(EXIT_OK if not (n_fail or n_err) else EXIT_GATE_FAILED)
