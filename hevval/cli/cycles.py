"""``hevval cycles``: the shipped drive cycles and their statistics."""

from __future__ import annotations

import typer

from hevval.cli._common import guarded


def register(app: typer.Typer) -> None:
    @app.command("cycles")
    @guarded
    def cycles_cmd() -> None:
        """List shipped cycles with duration, distance, max and mean speed."""
        from rich.console import Console
        from rich.table import Table

        from hevval.sim.cycles import SHIPPED, load_cycle

        table = Table(title="shipped drive cycles (datasets/cycles/)")
        for col in ("name", "cycle", "duration s", "distance km", "max km/h", "mean km/h"):
            table.add_column(col, justify="left" if col in ("name", "cycle") else "right")
        for name, (_, title) in SHIPPED.items():
            s = load_cycle(name).stats()
            table.add_row(name, title, f"{s['duration_s']:.0f}", f"{s['distance_km']:.3f}",
                          f"{s['max_speed_kmh']:.1f}", f"{s['mean_speed_kmh']:.2f}")
        Console(width=120).print(table)
