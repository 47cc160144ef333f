"""``hevval ecms-tables``: regenerate the explicit WL-ECMS tables from the maps."""

from __future__ import annotations

from typing import Optional

import typer

from hevval.cli._common import guarded


def register(app: typer.Typer) -> None:
    @app.command("ecms-tables")
    @guarded
    def ecms_tables_cmd(
        vehicle: Optional[str] = typer.Option(None, "--vehicle", help="Vehicle directory (default: reference bus)."),
    ) -> None:
        """Fit Willans lines to the engine and motor maps and write T*_dem and T*_m,HEV beside vehicle.toml."""
        from hevval.models.params import default_vehicle_dir, load_vehicle
        from hevval.sim.hcu.ecms import write_tables

        veh = load_vehicle(vehicle or default_vehicle_dir())
        veh.require_simulator()
        path = write_tables(veh)
        typer.echo(f"wrote {path}")
