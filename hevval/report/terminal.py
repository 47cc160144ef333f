"""The terminal table, laid out like the paper's Table 3."""

from __future__ import annotations

import math

from hevval.metrics.gates import FAIL, PASS
from hevval.validation.result import OK, ValidationResult


def _f(x: float, digits: int = 4) -> str:
    return "-" if x is None or math.isnan(x) else f"{x:.{digits}g}"


def render(result: ValidationResult, console=None, verbose: bool = False) -> None:
    """Print the checks table and the gate summary with rich."""
    from rich.console import Console
    from rich.table import Table

    if console is None:
        console = Console()
        if not console.is_terminal:  # piped or in CI: no terminal width to respect, keep rows whole
            console = Console(width=max(console.width, 130))
    from rich.markup import escape as _markup

    from hevval.core.errors import escape as _controls

    def esc(text) -> str:  # a run path or a name from inside a log: no markup, no control sequences
        return _markup(_controls(str(text)))

    title = (f"hevval validate: {esc(result.source)}  (vehicle {esc(result.vehicle_name)}, {result.rate:g} Hz, "
             f"{result.t[-1]:.0f} s)")
    table = Table(title=title, title_justify="left")
    for col, just in [("check", "left"), ("unit", "left"), ("slope a", "right"), ("offset b", "right"),
                      ("R²", "right"), ("SDFE", "right"), ("RMSE", "right"), ("FIT %", "right"),
                      ("lag s", "right"), ("gates", "left")]:
        table.add_column(col, justify=just)
    by_check: dict[str, list] = {}
    for g in result.gates:
        by_check.setdefault(g.check, []).append(g)
    for c in result.checks:
        gates = by_check.get(c.name, [])
        fails = [g for g in gates if g.status == FAIL]
        verdict = ("[red]FAIL " + ", ".join(g.metric for g in fails) + "[/]") if fails else (
            "[green]pass[/]" if gates and all(g.status == PASS for g in gates) else "-")
        unit = c.unit if c.unit not in ("", "1") else "-"
        if c.status != OK:
            table.add_row(c.name, unit, *(["-"] * 7), f"[yellow]skipped[/]: {esc(c.reason)}" + (f"; {verdict}" if fails else ""))
            continue
        m = c.metrics
        table.add_row(c.name, unit, _f(m.slope), _f(m.offset), _f(m.r2), _f(m.sdfe), _f(m.rmse),
                      _f(m.fit_percent, 3), _f(m.lag_s, 3), verdict)
    console.print(table)
    if verbose:
        for c in result.checks:
            initial = tuple(f"{n}(t=0)" for n in c.initial)
            console.print(f"  {c.name}: {', '.join(c.inputs + initial)} -> {c.output}   eq. {c.equations}")
        # how the mapping's channels got their units; "taken as SI" is a source without a unit
        meta = getattr(getattr(result, "run", None), "meta", None)
        for ch, u in ((getattr(meta, "extra", None) or {}).get("unit_sources") or {}).items():
            how = "taken as SI (the source has no unit)" if u["from"] is None else f"{u['from']} -> {u['to']} ({u['by']})"
            console.print(f"  unit of {ch}: {how}")
        # decoded with a remark (a UDS answer longer than its DBC message): said once, here
        for n in (getattr(meta, "extra", None) or {}).get("notices") or []:
            console.print(f"  decoding: {esc(n)}")
    for c in result.checks:
        if c.status == OK and c.metrics.reason:
            console.print(f"  [yellow]{c.name}[/]: {esc(c.metrics.reason)}")
    d = result.extras.get("drivability")
    if d is not None:
        a, j = d.acceleration_stats, d.jerk_stats
        console.print(f"drivability ({d.cutoff:g} Hz zero-phase Butterworth, order {d.order}, {d.rate:g} Hz): "
                      f"acceleration {a.min:+.2f} .. {a.max:+.2f} m/s², {100 * a.share_beyond:.2f} % beyond ±{a.limit:g}; "
                      f"jerk {j.min:+.2f} .. {j.max:+.2f} m/s³, {100 * j.share_beyond:.2f} % beyond ±{j.limit:g}")
    for v in result.initial:
        console.print(f"initial {v.channel} = {v.value:.4g} {v.how}")
    failed = result.failed_gates
    nothing = result.nothing_validated
    if nothing:
        console.print(f"[red bold]FAIL: {nothing}[/]" + ("" if result.gates else " (no gates applied)"))
    elif not result.gates:
        console.print("no gates applied")
    elif failed:
        console.print(f"[red bold]{len(failed)} of {len(result.gates)} gates failed[/] ({esc(result.gates_source)}):")
        for g in failed:
            console.print(f"  {g.check}: {esc(g.message)}")
    elif not nothing:
        console.print(f"[green bold]all {len(result.gates)} gates passed[/] ({esc(result.gates_source)})")
