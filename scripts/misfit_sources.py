"""Which effect of the emulated bench each validation misfit comes from.

    python scripts/misfit_sources.py [--cycle ctcbc] [--seed 7] [--metric r2]

Runs the emulated bench of ``--cycle`` with every effect on, then with each effect
switched off alone (the others unchanged: every random number is drawn whatever the
switches say), and validates each log against the nominal model.  Prints the metric
per check: the row "all on" is the shipped sample's fit; a row "- effect" is the fit
without that effect, so the difference is that effect's share of the misfit (effects
interact, so the shares need not add up).  The last row is the perfect bench.  The
table in ``docs/emulate.md`` comes from this script.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import fields
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def switches():
    from hevval.emulate.truth import Imperfections

    return [f.name for f in fields(Imperfections) if f.type in ("bool", bool)]


def fits(cycle: str, seed: int, imperfections) -> dict:
    from hevval.emulate.bench import emulate
    from hevval.models.params import default_vehicle_dir, load_vehicle
    from hevval.validation.pipeline import validate

    run = emulate(cycle, seed=seed, imperfections=imperfections).to_run(20.0)
    return {c.name: c.metrics for c in validate(run, load_vehicle(default_vehicle_dir())).checks}


def main(argv=None) -> int:
    from hevval.emulate.truth import Imperfections

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycle", default="ctcbc")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--metric", default="r2", help="a fit metric: r2, slope, sdfe, rmse, ...")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows = [("all on", fits(a.cycle, a.seed, Imperfections()))]
    for name in switches():
        rows.append((f"- {name}", fits(a.cycle, a.seed, Imperfections().without(name))))
    rows.append(("perfect bench", fits(a.cycle, a.seed, Imperfections.none())))
    checks = list(rows[0][1])
    print(f"{a.metric} of each check, {a.cycle} seed {a.seed} ({time.perf_counter() - t0:.0f} s)")
    print("| bench | " + " | ".join(checks) + " |")
    print("|---|" + "---|" * len(checks))
    for label, m in rows:
        print(f"| {label} | " + " | ".join(f"{getattr(m[c], a.metric):.4g}" for c in checks) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
