"""The terminal table, laid out like the paper's Table 3."""

from __future__ import annotations

import math

from hevval.metrics.gates import FAIL, PASS
from hevval.validation.result import OK, ValidationResult


def _f(x: float, digits: int = 4) -> str:
    return "-" if x is None or math.isnan(x) else f"{x:.{digits}g}"


def _where(failures, limit: int = 4) -> str:
    """``t = 12.3-15 s (55), 300 s (1)`` for model failures (t0, t1, samples)."""
    parts = [(f"{a:.6g} s" if a == b else f"{a:.6g}-{b:.6g} s") + f" ({k})" for a, b, k in failures[:limit]]
    more = f" and {len(failures) - limit} more" if len(failures) > limit else ""
    return "t = " + ", ".join(parts) + more


def _bound(g) -> str:
    if g is None:
        return "-"
    if g.min is not None and g.max is not None:
        return f"{g.min:g} .. {g.max:g}"
    return f">= {g.min:g}" if g.min is not None else f"<= {g.max:g}"


def render(result: ValidationResult, console=None, verbose: bool = False) -> None:
    """Print the checks table, the cycle totals and the verdict with rich (all read from the result's verdict)."""
    from rich.console import Console
    from rich.table import Table

    if console is None:
        console = Console()
        if not console.is_terminal:  # piped or in CI: no terminal width to respect, keep rows whole
            console = Console(width=max(console.width, 140))
    from rich.markup import escape as _markup

    from hevval.core.errors import escape as _controls

    def esc(text) -> str:  # a run path or a name from inside a log: no markup, no control sequences
        return _markup(_controls(str(text)))

    verdict = result.verdict
    title = (f"hevval validate: {esc(result.source)}  (vehicle {esc(result.vehicle_name)}, {result.rate:g} Hz, "
             f"{result.t[-1]:.0f} s)")
    table = Table(title=title, title_justify="left")
    for col, just in [("check", "left"), ("unit", "left"), ("n", "right"), ("slope a", "right"),
                      ("offset b", "right"), ("bias", "right"), ("R²", "right"), ("SDFE", "right"),
                      ("RMSE", "right"), ("FIT %", "right"), ("lag s", "right"), ("gates", "left")]:
        table.add_column(col, justify=just)
    gate_of = {(g.check, g.metric): g for g in result.gates}
    for c in result.checks:
        v = verdict.checks.get(c.name)
        state = "-" if v is None else v.state
        shown = ("[red]FAIL " + ", ".join(v.failed) + "[/]") if state == FAIL else (
            "[green]pass[/]" if state == PASS else "-")
        unit = c.unit if c.unit not in ("", "1") else "-"
        if c.status != OK:
            table.add_row(c.name, unit, *(["-"] * 9), f"[yellow]skipped[/]: {esc(c.reason)}"
                          + (f"; {shown}" if state == FAIL else ""))
            continue
        m = c.metrics
        table.add_row(c.name, unit, str(m.n), _f(m.slope), _f(m.offset), _f(m.bias), _f(m.r2), _f(m.sdfe),
                      _f(m.rmse), _f(m.fit_percent, 3), _f(m.lag_s, 3), shown)
    console.print(table)
    totals = [(c, tot) for c in result.checks if c.status == OK for tot in c.totals]
    if totals:
        tt = Table(title="cycle totals (as Table 5): error = (simulated - measured) / measured", title_justify="left")
        for col, just in [("check", "left"), ("total", "left"), ("unit", "left"), ("measured", "right"),
                          ("simulated", "right"), ("error %", "right"), ("gate %", "right"), ("", "left")]:
            tt.add_column(col, justify=just)
        for c, tot in totals:
            g = gate_of.get((c.name, tot.name))
            mark = "" if g is None else ("[red]FAIL[/]" if g.status == FAIL else "[green]pass[/]" if g.status == PASS
                                         else g.status)
            tt.add_row(c.name, tot.quantity, tot.unit, _f(tot.measured, 5), _f(tot.simulated, 5),
                       _f(tot.error_percent, 3), _bound(g), mark)
        console.print(tt)
    if verbose:
        for c in result.checks:
            initial = tuple(f"{n}(t=0)" for n in c.initial)
            console.print(f"  {c.name}: {', '.join(c.inputs + initial)} -> {c.output}   eq. {c.equations}")
            s = c.sampling
            if s is not None:
                ins = ", ".join(f"{k} {_f(v, 3)} Hz" for k, v in s.inputs_hz.items())
                at = (f"scored at its {c.metrics.n} logged instants" if s.at_measured_instants
                      else f"scored on the grid ({c.metrics.n} samples)")
                console.print(f"    {c.output} logged at {_f(s.output_hz, 3)} Hz ({s.output_samples} samples in its "
                              f"{c.t[-1] - c.t[0]:.6g} s window), grid {s.grid_hz:g} Hz: upsampling "
                              f"x{_f(s.upsampling, 3)}; {at}; inputs {ins}")
        # how the mapping's channels got their units; "taken as SI" is a source without a unit
        meta = getattr(getattr(result, "run", None), "meta", None)
        for ch, u in ((getattr(meta, "extra", None) or {}).get("unit_sources") or {}).items():
            how = "taken as SI (the source has no unit)" if u["from"] is None else f"{u['from']} -> {u['to']} ({u['by']})"
            console.print(f"  unit of {ch}: {how}")
        # decoded with a remark (a UDS answer longer than its DBC message): said once, here
        for n in (getattr(meta, "extra", None) or {}).get("notices") or []:
            console.print(f"  decoding: {esc(n)}")
    for c in result.checks:
        if c.status != OK:
            continue
        if c.model_failures:
            console.print(f"  [red]{c.name}[/]: the model gave no value at {c.model_failure_count} sample(s) where it "
                          f"is declared defined (coverage {_f(c.metrics.coverage, 6)}): {_where(c.model_failures)}")
        for why, k in c.excluded.items():
            console.print(f"  {c.name}: {k} sample(s) not scored ({esc(why)})")
        if c.sampling is not None and c.sampling.at_measured_instants and not verbose:
            console.print(f"  {c.name}: {c.output} logged at {_f(c.sampling.output_hz, 3)} Hz: scored at its "
                          f"{c.metrics.n} logged instants (grid upsampling x{_f(c.sampling.upsampling, 3)})")
        if c.metrics.reason:
            console.print(f"  [yellow]{c.name}[/]: {esc(c.metrics.reason)}")
        for note in c.notes:
            if verbose or "restarted" in note or "not scored" in note:
                console.print(f"  {c.name}: {esc(note)}")
    d = result.extras.get("drivability")
    if d is not None:
        a, j = d.acceleration_stats, d.jerk_stats
        console.print(f"drivability ({d.cutoff:g} Hz zero-phase Butterworth, order {d.order}, {d.rate:g} Hz): "
                      f"acceleration {a.min:+.2f} .. {a.max:+.2f} m/s², {100 * a.share_beyond:.2f} % beyond ±{a.limit:g}; "
                      f"jerk {j.min:+.2f} .. {j.max:+.2f} m/s³, {100 * j.share_beyond:.2f} % beyond ±{j.limit:g}")
    for v in result.initial:
        console.print(f"initial {v.channel} = {v.value:.4g} {v.how}")
    failed = verdict.failed_gates
    nothing = verdict.nothing_validated
    if nothing:
        console.print(f"[red bold]FAIL: {nothing}[/]" + ("" if result.gates else " (no gates applied)"))
    elif not result.gates:
        console.print("no gates applied")
    elif failed:
        console.print(f"[red bold]{len(failed)} of {len(result.gates)} gates failed[/] ({esc(result.gates_source)}):")
        for g in failed:
            console.print(f"  {g.check}: {esc(g.message)}")
    else:
        console.print(f"[green bold]all {len(result.gates)} gates passed[/] ({esc(result.gates_source)})")
