"""``hevval inspect LOG``: messages, signals, rates, gaps, unknown IDs, decode errors."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from hevval.cli._common import guarded


def _f(x: float, digits: int = 3) -> str:
    return "-" if x != x else f"{x:.{digits}f}"


def render(rep) -> None:
    """Print a :class:`hevval.ingest.survey.LogReport` as rich tables."""
    from rich.console import Console
    from rich.markup import escape as _markup
    from rich.table import Table

    from hevval.core.errors import escape as _controls

    def escape(text) -> str:  # names from inside a log: no rich markup, no terminal control sequences
        return _markup(_controls(str(text)))

    import sys

    # a pipe or file gets wide tables instead of rich's 80-column default
    con = Console(width=None if sys.stdout.isatty() else 160)
    head = f"[bold]{escape(rep.path)}[/bold] ({rep.format})"
    if rep.frames is not None:
        head += f": {rep.frames} frames on {', '.join(rep.buses) or 'no bus'}"
    con.print(head)
    if rep.messages:
        tab = Table(title="messages and signals", show_lines=False)
        for col in ("bus", "message / signal", "id", "count", "rate [Hz]", "max gap [s]", "jitter [s]",
                    "unit", "decode errors"):
            tab.add_column(escape(col), justify="right" if col in ("count", "rate [Hz]", "max gap [s]", "jitter [s]",
                                                          "decode errors") else "left")
        for m in rep.messages:
            errs = escape("; ".join(f"{k}: {v}" for k, v in m.errors.items()) or "0")
            tm = m.timing
            tab.add_row(escape(m.bus), f"[bold]{escape(m.name)}[/bold]", m.frame_id, str(tm.count), _f(tm.rate, 2),
                        _f(tm.max_gap, 4), _f(tm.jitter, 5), "", errs)
            for s, st in m.signals.items():
                tab.add_row("", escape(f"  .{s}"), "", str(st.count), _f(st.rate, 2), _f(st.max_gap, 4),
                            _f(st.jitter, 5), escape(m.units.get(s, "")), "")
        con.print(tab)
    if rep.channels:
        tab = Table(title="channels")
        # a repeated stamp is no sample at twice the rate: rates are of distinct stamps, repeats counted apart
        repeats = any(st.repeated for st in rep.channels.values())
        for col in ("channel", "count", "rate [Hz]", "max gap [s]", "jitter [s]", "unit") + (
                ("repeated stamps",) if repeats else ()):
            tab.add_column(escape(col), justify="left" if col in ("channel", "unit") else "right")
        for n, st in rep.channels.items():
            tab.add_row(escape(n), str(st.count), _f(st.rate, 2), _f(st.max_gap, 4), _f(st.jitter, 5),
                        escape(rep.units.get(n, "")), *((str(st.repeated),) if repeats else ()))
        con.print(tab)
    if rep.unknown_ids:
        tab = Table(title="frames with no DBC entry")
        tab.add_column("id")
        tab.add_column("frames", justify="right")
        for k, v in rep.unknown_ids.items():
            tab.add_row(escape(k), str(v))
        con.print(tab)
    if rep.mapped:
        tab = Table(title="mapped channels")
        for col in ("channel", "source", "unit found", "converted", "count", "rate [Hz]", "max gap [s]"):
            tab.add_column(escape(col), justify="right" if col in ("count", "rate [Hz]", "max gap [s]") else "left")
        for m in rep.mapped:
            conv = "taken as SI" if m.used is None else f"{m.used} -> {m.to} ({m.by})"
            tab.add_row(escape(m.channel), escape(m.source), escape(m.found or "(none)"), escape(conv),
                        str(m.timing.count), _f(m.timing.rate, 2), _f(m.timing.max_gap, 4))
        con.print(tab)
    if rep.isotp:
        tab = Table(title="ISO-TP pairs (bus:request->response)")
        for col in ("pair", "responses", "broken", "other frames", "DIDs seen (responses)"):
            tab.add_column(escape(col), justify="right" if col in ("responses", "broken") else "left")
        from hevval.ingest.isotp import BROKEN

        for p in rep.isotp:
            why = ", ".join(f"{k} {p.counts[k]}" for k in BROKEN if p.counts[k])
            other = ", ".join(f"{k} {p.counts[k]}" for k in ("stray_cf", "flow_control", "invalid") if p.counts[k])
            tab.add_row(escape(p.label), str(p.responses), str(p.broken) + (f" ({why})" if why else ""),
                        escape(other or "-"), escape(", ".join(f"{k} ({v})" for k, v in p.dids.items()) or "-"))
        con.print(tab)
    errs = rep.decode_errors
    if rep.frames is not None and rep.messages and any(m.decoded for m in rep.messages):
        con.print(f"decode errors: {sum(errs.values())} frames" + (f" ({', '.join(f'{k}: {v}' for k, v in errs.items())})"
                                                                  if errs else ""))
    for k, v in rep.notes.items():
        con.print(escape(f"{k}: {v}"))
    from hevval.ingest import warn

    warn(rep.path, {"warnings": rep.warnings})  # on stderr, as validate and ingest print them


def register(app: typer.Typer) -> None:
    @app.command("inspect")
    @guarded
    def inspect_cmd(
        log: Path = typer.Argument(..., help="Log file: .log/.asc/.blf/.trc, .mf4, .csv, .mcap, .parquet"),
        dbc: Optional[List[Path]] = typer.Option(None, "--dbc", help="DBC file for raw CAN frames (repeatable)."),
        mapping: Optional[Path] = typer.Option(None, "--mapping", help="Mapping TOML ([can] section, [time])."),
    ) -> None:
        """Show messages, signals, rates, gaps, jitter, unknown IDs and decode errors of a log;
        with --mapping also each mapped channel's source, unit as found, unit converted to, rate and
        gaps; for ISO-TP diagnostic polling the responses, broken responses and DIDs per pair."""
        from hevval.ingest.survey import inspect_log

        render(inspect_log(log, dbc=list(dbc) if dbc else None, mapping=mapping))
