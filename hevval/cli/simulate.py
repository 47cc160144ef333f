"""``hevval simulate``: the integrated powertrain-controller model over a drive cycle."""

from __future__ import annotations

from typing import Optional

import typer

from hevval.cli._common import announce_simulator_build, guarded, output_option


def register(app: typer.Typer) -> None:
    @app.command("simulate")
    @guarded
    def simulate_cmd(
        cycle: str = typer.Option(..., "--cycle", help="Shipped cycle name (see `hevval cycles`) or a CSV path."),
        output: Optional[str] = output_option("-o", "--output",
                                              help="Output run (.csv, .mcap or .parquet); without it nothing is written."),
        vehicle: Optional[str] = typer.Option(None, "--vehicle", help="Vehicle directory (default: reference bus)."),
        soc0: float = typer.Option(0.6, "--soc0", help="Initial state of charge, 0..1."),
        mu: Optional[str] = typer.Option(None, "--mu", help="Equivalence factor mu*: a number or 'auto'."),
        dt: float = typer.Option(0.01, "--dt", help="Fixed step, seconds."),
        rate: float = typer.Option(100.0, "--rate", help="Output rate, Hz; must divide 1/dt."),
        summary: bool = typer.Option(False, "--summary", help="Print fuel, SOC, shifts, tracking error."),
        ems: Optional[str] = typer.Option(None, "--ems", help="Energy management: t-ecms, wl-ecms or rule "
                                                              "(default: the vehicle's [ems] strategy)."),
        mu_pi: bool = typer.Option(True, "--mu-pi/--no-mu-pi", help="Online PI adaptation (31) of mu* on/off."),
        mcap_encoding: str = typer.Option("cdr", "--mcap-encoding", help="Messages of an .mcap output: cdr (ROS 2 "
                                          "ros2msg + CDR, binary, what Foxglove decodes) or json."),
    ) -> None:
        """Simulate the vehicle over a cycle and write every canonical channel."""
        from pathlib import Path

        from hevval.core.errors import HevvalInputError
        from hevval.ingest import WRITERS, write
        from hevval.sim.simulate import simulate

        from hevval.ingest.mcap import check_encoding

        check_encoding(mcap_encoding)
        if output is None and not summary:
            raise HevvalInputError(None, "nothing to do: give -o OUT to write the run, --summary to print it, or both")
        out = None if output is None else Path(output)
        if out is not None and out.suffix.lower() not in WRITERS:
            raise HevvalInputError(out, f"unknown output type '{out.suffix or '(none)'}' "
                                        f"(known: {', '.join(sorted(WRITERS))})")
        import importlib.util

        if out is not None and importlib.util.find_spec(WRITERS[out.suffix.lower()]) is None:
            raise HevvalInputError(out, f"no writer for '{out.suffix}' in this installation")
        announce_simulator_build()
        res = simulate(cycle, vehicle=vehicle, soc0=soc0, mu=mu, dt=dt, rate=rate, strategy=ems, adapt=mu_pi)
        if out is not None:
            write(res.run, out, mcap_encoding=mcap_encoding)
        if summary:
            for line in res.summary.lines():
                typer.echo(line)
        if out is not None:
            typer.echo(f"wrote {out} ({len(res.run)} samples, {len(res.run.names)} channels)")
