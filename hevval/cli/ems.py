"""``hevval ems``: the energy-management study (issue 13) -- ``dp``, ``compare``, ``maps``."""

from __future__ import annotations

import json
from typing import Optional

import typer

from hevval.cli._common import guarded


def _write_json(path: str, doc: dict) -> None:
    from hevval.atomic import write_text

    write_text(path, json.dumps(doc, indent=2) + "\n")


def _check_suffix(path: Optional[str], suffix: str) -> None:
    from pathlib import Path

    from hevval.errors import HevvalInputError

    if path is not None and Path(path).suffix.lower() != suffix:
        raise HevvalInputError(path, f"expected a {suffix} file")


def register(app: typer.Typer) -> None:
    ems = typer.Typer(help="Energy-management study: DP optimum, T-ECMS / WL-ECMS / rule comparison, maps.",
                      no_args_is_help=True)
    app.add_typer(ems, name="ems")

    @ems.command("dp")
    @guarded
    def dp_cmd(
        cycle: str = typer.Option(..., "--cycle", help="Shipped cycle name or a CSV path."),
        vehicle: Optional[str] = typer.Option(None, "--vehicle", help="Vehicle directory (default: reference bus)."),
        soc0: float = typer.Option(0.6, "--soc0", help="Initial (and final) SOC, 0..1."),
        soc_points: int = typer.Option(301, "--soc-points", min=3, max=100001, help="SOC grid points."),
        splits: int = typer.Option(41, "--splits", min=1, max=1001, help="Motor-torque splits per gear (+ EV)."),
        final_tol: float = typer.Option(5e-4, "--final-tol", min=0.0, max=0.1, help="Final SOC band, +- absolute."),
        json_out: Optional[str] = typer.Option(None, "--json", help="Write the result as JSON."),
        output: Optional[str] = typer.Option(None, "-o", "--output", help="Write the trajectory (.parquet)."),
    ) -> None:
        """Global fuel optimum by dynamic programming on the quasi-static backward model."""
        from hevval.errors import HevvalInputError
        from hevval.ems.dp import optimise

        _check_suffix(json_out, ".json")
        _check_suffix(output, ".parquet")
        try:
            res = optimise(cycle, vehicle, soc0=soc0, soc_points=soc_points, n_splits=splits, final_tol=final_tol)
        except ValueError as e:
            raise HevvalInputError(cycle, str(e)) from None
        doc = {"cycle": res.cycle, "fuel_l_per_100km": res.fuel_l_per_100km, "fuel_kg": res.fuel_kg,
               "distance_km": res.distance_m / 1e3, "soc0": float(res.soc[0]), "soc_final": float(res.soc[-1]),
               "delta_soc": res.delta_soc, "final_band": list(res.final_band),
               "dp_grid": {"soc_points": res.soc_points, "gears": res.n_gears, "splits": res.n_splits},
               "dp_time_s": res.time_s, "capped_steps": res.capped_steps}
        typer.echo(f"DP {res.cycle}: {res.fuel_l_per_100km:.3f} L/100 km ({res.fuel_kg:.4f} kg), SOC "
                   f"{res.soc[0]:.4f} -> {res.soc[-1]:.4f}; grid {res.soc_points} SOC x {res.n_gears} gears x "
                   f"{res.n_splits} splits (+ EV), {res.time_s:.2f} s")
        if json_out:
            _write_json(json_out, doc)
        if output:
            import pyarrow as pa
            import pyarrow.parquet as pq

            from hevval.atomic import atomic_path

            with atomic_path(output) as tmp:
                pq.write_table(pa.table(res.trajectory()), tmp)
            typer.echo(f"wrote {output} ({res.control.size} steps)")
