"""The full energy-management study (issue 13): Table 4 with DP, T-ECMS, WL-ECMS and the rule
baseline over the paper's five cycles, in the closed-loop simulator (DP on the backward model).

    python benchmarks/bench_ems_study.py [--cycles ctcbc,ece15,...] [--json out.json] [--no-mu-pi]

Prints the table (charge-sustaining fuel, final SOC changes, each relative to T-ECMS), the
time per control step of each online strategy (thread CPU time) and of a vectorised numpy
T-ECMS, T-ECMS on finer torque grids, the DP's grid and time, the wall time of the study
and the load average.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

CYCLES = "ctcbc,ece15,manhattan,wvu_interstate,hwfet"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", default=CYCLES)
    ap.add_argument("--json", default=None)
    ap.add_argument("--no-mu-pi", action="store_true", help="mu* constant, PI adaptation (31) off")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    from hevval.ems.study import run_study, table_lines

    def progress(s):
        print(f"  {s.cycle}: done at {time.perf_counter() - t0:.0f} s", flush=True)

    studies, doc = run_study(args.cycles.split(","), adapt=not args.no_mu_pi, progress=progress)
    wall = time.perf_counter() - t0
    print("\n".join(table_lines(doc)))
    a = doc["average"]
    print(f"WL-ECMS time per step / T-ECMS's: {100 * a['wl_ecms']['time_relative_to_t_ecms']:.2f} %")
    vec = [c["strategies"]["t_ecms"]["numpy_vectorised_time_per_step_s"] for c in doc["cycles"]]
    print(f"vectorised numpy T-ECMS: {1e6 * sum(vec) / len(vec):.1f} us per propelling step "
          f"(WL-ECMS / that: {100 * a['wl_ecms']['time_per_step_s'] / (sum(vec) / len(vec)):.3f} %)")
    for c in doc["cycles"]:
        s = c["strategies"]
        print(f"  {c['cycle']}: mu* T-ECMS {s['t_ecms']['mu']:.3f}, WL-ECMS {s['wl_ecms']['mu']:.3f}, "
              f"rule {s['rule']['mu']:.3f}; DP {c['dp_grid']} in {c['dp_time_s']:.2f} s; shifts T/WL/rule "
              f"{s['t_ecms']['n_shifts']}/{s['wl_ecms']['n_shifts']}/{s['rule']['n_shifts']}")
    print(f"study wall time {wall:.0f} s; load average {' '.join(f'{x:.2f}' for x in os.getloadavg())} "
          f"on {os.cpu_count()} CPUs")
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
