"""``hevval ecms-tables``: regenerate the explicit WL-ECMS tables from the maps."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from hevval.cli._common import guarded, output_option


def register(app: typer.Typer) -> None:
    @app.command("ecms-tables")
    @guarded
    def ecms_tables_cmd(
        vehicle: Optional[str] = typer.Option(None, "--vehicle", help="Vehicle directory (default: reference bus)."),
        output: Optional[Path] = output_option("-o", "--output", help="Write the tables here instead of beside "
                                               "vehicle.toml (needed for the bus inside an installed package)."),
    ) -> None:
        """Fit Willans lines to the engine and motor maps and write T*_dem and T*_m,HEV beside vehicle.toml."""
        from hevval.core.errors import HevvalInputError
        from hevval.core.resources import inside_installed_package
        from hevval.models.params import default_vehicle_dir, load_vehicle
        from hevval.sim.hcu.ecms import tables_path, write_tables

        veh = load_vehicle(vehicle or default_vehicle_dir())
        target = output if output is not None else tables_path(veh)
        if inside_installed_package(target):  # an installation's files are not the user's to rewrite
            raise HevvalInputError(target, "is inside the installed hevval package; write the tables elsewhere "
                                           "with -o FILE, or copy the vehicle folder and give --vehicle COPY")
        veh.require_simulator()
        path = write_tables(veh, target)
        typer.echo(f"wrote {path}")
