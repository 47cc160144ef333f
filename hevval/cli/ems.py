"""``hevval ems``: the energy-management study (issue 13) -- ``dp``, ``compare``, ``maps``."""

from __future__ import annotations

import json
from typing import Optional

import typer

from hevval.cli._common import guarded


def _write_json(path: str, doc: dict) -> None:
    from hevval.core.atomic import write_text

    write_text(path, json.dumps(doc, indent=2) + "\n")


def _check_suffix(path: Optional[str], suffix: str) -> None:
    from pathlib import Path

    from hevval.core.errors import HevvalInputError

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
        from hevval.core.errors import HevvalInputError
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

            from hevval.core.atomic import atomic_path

            with atomic_path(output) as tmp:
                pq.write_table(pa.table(res.trajectory()), tmp)
            typer.echo(f"wrote {output} ({res.control.size} steps)")

    @ems.command("compare")
    @guarded
    def compare_cmd(
        cycles: str = typer.Option("ctcbc,ece15,manhattan,wvu_interstate,hwfet", "--cycles",
                                   help="Comma-separated shipped cycle names or CSV paths."),
        vehicle: Optional[str] = typer.Option(None, "--vehicle", help="Vehicle directory (default: reference bus)."),
        soc0: float = typer.Option(0.6, "--soc0", help="Initial SOC, 0..1."),
        mu_pi: bool = typer.Option(True, "--mu-pi/--no-mu-pi", help="Online PI adaptation (31) of mu* on/off."),
        json_out: Optional[str] = typer.Option(None, "--json", help="Write Table 4 as JSON."),
        html_out: Optional[str] = typer.Option(None, "--html", help="Write the study as self-contained HTML."),
    ) -> None:
        """DP, T-ECMS (29), WL-ECMS (30) and the rule baseline over cycles: the paper's Table 4."""
        from hevval.core.errors import HevvalInputError
        from hevval.models.params import default_vehicle_dir, load_vehicle
        from hevval.sim.cycles import load_cycle

        _check_suffix(json_out, ".json")
        _check_suffix(html_out, ".html")
        names = [c.strip() for c in cycles.split(",") if c.strip()]
        if not names:
            raise HevvalInputError(None, "--cycles is empty")
        cycs = [load_cycle(c) for c in names]  # bad names fail here, before any work
        veh = load_vehicle(vehicle or default_vehicle_dir())
        from hevval.cli._common import announce_simulator_build
        from hevval.ems.study import run_study, table_lines

        announce_simulator_build()
        try:
            studies, doc = run_study(cycs, veh, soc0=soc0, adapt=mu_pi,
                                     progress=lambda s: typer.echo(f"{s.cycle}: done", err=True))
        except ValueError as e:
            raise HevvalInputError(None, str(e)) from None
        for line in table_lines(doc):
            typer.echo(line)
        if json_out:
            _write_json(json_out, doc)
            typer.echo(f"wrote {json_out}")
        if html_out:
            from hevval.core.atomic import write_text
            from hevval.ems.study_page import study_page

            write_text(html_out, study_page(studies, doc, veh))
            typer.echo(f"wrote {html_out}")

    @ems.command("maps")
    @guarded
    def maps_cmd(
        vehicle: Optional[str] = typer.Option(None, "--vehicle", help="Vehicle directory (default: reference bus)."),
        mu: float = typer.Option(2.6, "--mu", min=0.1, max=20.0, help="Equivalence factor of the T-ECMS shift lines."),
        soc: float = typer.Option(0.6, "--soc", min=0.0, max=1.0, help="SOC of the T-ECMS shift lines."),
        html_out: Optional[str] = typer.Option(None, "--html", help="Write Figs. 7-9 as self-contained HTML."),
    ) -> None:
        """Figs. 7-9: regulated vs T-ECMS-derived shift lines, T*_dem(mu, w), T*_m,HEV(mu, w)."""
        import numpy as np

        from hevval.ems.maps import shift_lines, split_tables
        from hevval.models.params import default_vehicle_dir, load_vehicle

        _check_suffix(html_out, ".html")
        veh = load_vehicle(vehicle or default_vehicle_dir())
        lines = shift_lines(veh, mu=mu, soc=soc)
        typer.echo(f"shift lines at mu {mu:g}, SOC {soc:g}: vehicle speed [km/h] of each upshift, "
                   f"regulated / T-ECMS, at accelerator {lines.pedal[0]:.1f} .. {lines.pedal[-1]:.1f}")
        for g in range(lines.regulated_up.shape[0]):
            reg = " ".join(f"{x * 3.6:5.1f}" for x in lines.regulated_up[g])
            ecm = " ".join(f"{x * 3.6:5.1f}" for x in lines.ecms_up[g])
            typer.echo(f"  {g + 1}->{g + 2} regulated {reg}")
            typer.echo(f"       T-ECMS    {ecm}")
        w, t_dem, t_mh = split_tables(veh)
        i = int(np.argmin(np.abs(w - 1400 * np.pi / 30)))
        typer.echo(f"T*_dem at {w[i] * 30 / np.pi:.0f} rpm: " + ", ".join(f"mu {m:g}: {v[i]:.0f} N m" for m, v in t_dem.items()))
        typer.echo(f"T*_m,HEV at {w[i] * 30 / np.pi:.0f} rpm: " + ", ".join(f"mu {m:g}: {v[i]:.0f} N m" for m, v in t_mh.items()))
        if html_out:
            from hevval.core.atomic import write_text
            from hevval.ems.study_page import maps_page

            write_text(html_out, maps_page(veh, mu=mu, soc=soc))
            typer.echo(f"wrote {html_out}")
