"""``hevval emulate``: a realistic bench log of the emulated test bench."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from hevval.cli._common import announce_simulator_build, guarded, output_option

#: the switches of :class:`hevval.emulate.truth.Imperfections`, written out so that ``--help`` does not
#: import the emulator (tests/test_emulate.py holds the two equal)
EFFECTS = ("perturb", "rc_battery", "hysteresis", "compliance", "engine_delay", "clutch_friction", "ripple", "noise",
           "quantisation", "offsets", "fuel_meter_lag", "jitter", "drops", "clock_offset")


def register(app: typer.Typer) -> None:
    app.command("emulate")(emulate)


@guarded
def emulate(
    cycle: str = typer.Option(..., "--cycle", help="Shipped cycle name or a cycle CSV."),
    output: list[Path] = output_option("-o", "--output",
                                      default=..., help="Output file(s): .mcap, .csv, .parquet, .log (+ .dbc, .toml), .mf4; "
                                           "repeatable; .gz compresses."),
    seed: int = typer.Option(7, "--seed", help="Seed of parameter spread and measurement noise."),
    vehicle: Optional[Path] = typer.Option(None, "--vehicle", help="Nominal vehicle directory."),
    soc0: float = typer.Option(0.6, "--soc0", help="Initial SOC."),
    without: Optional[list[str]] = typer.Option(None, "--without", help=f"Switch an effect off: {', '.join(EFFECTS)}."),
    perfect: bool = typer.Option(False, "--perfect", help="Switch every effect off (the nominal plant, exactly)."),
    mcap_encoding: str = typer.Option("cdr", "--mcap-encoding", help="Messages of an .mcap output: cdr (ROS 2 "
                                      "ros2msg + CDR, binary, what Foxglove decodes) or json."),
) -> None:
    """Emulate a bench run: a true plant unlike the nominal model, measured through realistic chains."""
    from hevval.emulate.bench import emulate as run_emulation
    from hevval.emulate.truth import Imperfections
    from hevval.emulate.writers import check_path, write
    from hevval.core.errors import HevvalInputError

    bad = [w for w in (without or []) if w not in EFFECTS]
    if bad:
        raise HevvalInputError(None, f"--without {bad[0]}: unknown effect (known: {', '.join(EFFECTS)})")
    from hevval.ingest.mcap import check_encoding

    check_encoding(mcap_encoding)
    for p in output:
        check_path(p)
    imp = Imperfections.none() if perfect else Imperfections().without(*(without or []))
    announce_simulator_build()
    log = run_emulation(cycle, seed=seed, imperfections=imp, vehicle=vehicle, soc0=soc0)
    for p in output:
        for written in write(log, p, mcap_encoding=mcap_encoding):
            typer.echo(f"wrote {written}")
