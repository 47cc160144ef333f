"""DP on the quasi-static backward model over a cycle (issue 13 target: >= 301 SOC x 6 gears
x 41 splits on CTCBC in under 5 s on the 2-core machine).

    python benchmarks/bench_dp.py [--cycle ctcbc] [--soc-points 301] [--splits 41] [--repeat 5]

Prints the cold first solve (loading numba's cached machine code, or compiling it when the
cache is empty), then the median and range of ``--repeat`` warm solves (boundary lines,
backward and forward pass), the control-table build apart, process CPU time, and the
load average, since other jobs on the machine inflate wall time.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycle", default="ctcbc")
    ap.add_argument("--soc-points", type=int, default=301)
    ap.add_argument("--splits", type=int, default=41)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    from hevval.ems.backward import control_table
    from hevval.ems.dp import solve
    from hevval.models.params import default_vehicle_dir, load_vehicle
    from hevval.sim.cycles import load_cycle

    veh = load_vehicle(default_vehicle_dir())
    cyc = load_cycle(args.cycle)
    t1 = time.perf_counter()
    tab = control_table(cyc, veh, n_splits=args.splits)
    t2 = time.perf_counter()
    cold = solve(tab, veh, soc_points=args.soc_points)
    warm, cpu = [], []
    for _ in range(args.repeat):
        c0 = time.process_time()
        r = solve(tab, veh, soc_points=args.soc_points)
        cpu.append(time.process_time() - c0)
        warm.append(r.time_s)
    med = statistics.median(warm)
    print(f"DP {cyc.name}: {tab.n_steps} steps x {args.soc_points} SOC x {tab.n_gears} gears x "
          f"({args.splits} splits + EV) = {tab.fuel.shape[1]} controls")
    print(f"fuel {r.fuel_l_per_100km:.3f} L/100 km, SOC {r.soc[0]:.4f} -> {r.soc[-1]:.4f}")
    print(f"imports + load {t1 - t0:.2f} s; control table {t2 - t1:.2f} s")
    print(f"cold solve {cold.time_s:.2f} s (numba cache load or compile)")
    print(f"warm solve median {med:.2f} s (min {min(warm):.2f}, max {max(warm):.2f}; CPU median "
          f"{statistics.median(cpu):.2f} s) -> target < 5 s: {'met' if med + (t2 - t1) < 5.0 else 'NOT met'} "
          f"(with the table {med + (t2 - t1):.2f} s)")
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} CPUs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
