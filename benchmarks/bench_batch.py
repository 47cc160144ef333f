"""A batch of 64 parameter variants (8 masses x 8 equivalence factors) over CTCBC.

    python benchmarks/bench_batch.py [--workers N]

Prints the total wall time (goal: under 30 s on 2 cores), including the first
call's numba compile or cache load, and the spread of the results.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    import numpy as np

    from hevval.sim.batch import run_batch

    masses = np.linspace(12000.0, 19000.0, 8)
    mus = np.linspace(2.2, 3.0, 8)
    variants = [{"mass": float(m), "mu_star": float(mu)} for m in masses for mu in mus]
    t1 = time.perf_counter()
    out = run_batch("ctcbc", variants, workers=args.workers)
    t2 = time.perf_counter()
    done = [s for s in out if s is not None]
    fuel = np.array([s.fuel_l_per_100km for s in done])
    soc = np.array([s.soc_final for s in done])
    print(f"64 variants (mass 12-19 t x mu* 2.2-3.0) over CTCBC at 10 ms on {args.workers} workers")
    print(f"batch wall time {t2 - t1:.2f} s (with imports {t2 - t0:.2f} s); {len(done)}/64 followed the cycle")
    print(f"fuel {fuel.min():.1f}-{fuel.max():.1f} L/100 km, final SOC {soc.min():.3f}-{soc.max():.3f}")
    print("under 30 s: " + ("yes" if t2 - t0 < 30.0 else "NO"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
