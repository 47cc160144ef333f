"""Terminal tables of a comparison: Table 5 and the control-signal fits."""

from __future__ import annotations

import math


def _f(x, digits=4):
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}g}"


def render(result, console=None) -> None:
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    if console is None:
        console = Console()
        if not console.is_terminal:
            console = Console(width=max(console.width, 120))
    console.print(f"A: {result.source_a}\nB: {result.source_b} (reference)\n"
                  f"lag of B behind A: {result.lag_s:+.3f} s (on {result.lag_channel or 'no common speed channel'}); "
                  f"{result.rate:g} Hz, fuel density {result.energy_a.fuel_density:g} kg/m³")
    t = Table(title="Energy statistics (Table 5)", title_justify="left")
    for col in ("quantity", "unit", "A", "B (reference)", "A − B", "error %"):
        t.add_column(col, justify="left" if col in ("quantity", "unit") else "right")
    for r in result.energy:
        diff = "-" if math.isnan(r.difference) else f"{r.difference:+.4g}"
        t.add_row(r.description, r.unit, _f(r.a), _f(r.b), diff, _f(r.error_percent, 3))
    console.print(t)
    console.print("error % = (A − B) / B; none for a signed balance (SOC change), whose reference is near zero")
    for w in result.warnings:
        console.print(f"[yellow]warning[/]: {escape(w)}")
    if result.fits:
        f = Table(title="Control signals (Fig. 14): A against B", title_justify="left")
        for col in ("channel", "slope a", "offset b", "R²", "SDFE", "RMSE", "lag s"):
            f.add_column(col, justify="left" if col == "channel" else "right")
        for s in result.fits:
            m = s.metrics
            f.add_row(s.channel, _f(m.slope), _f(m.offset), _f(m.r2), _f(m.sdfe), _f(m.rmse), _f(m.lag_s, 3))
        console.print(f)
