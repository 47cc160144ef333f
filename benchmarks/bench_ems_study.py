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
    ap.add_argument("--sensitivity", action="store_true",
                    help="only the CTCBC WL-ECMS sensitivities behind the 27.6 (paper) vs 25.3 L/100 km gap")
    args = ap.parse_args(argv)
    if args.sensitivity:
        return sensitivity()
    t0 = time.perf_counter()
    from hevval.ems.study import run_study, table_lines

    def progress(s):
        print(f"  {s.cycle}: done at {time.perf_counter() - t0:.0f} s", flush=True)

    studies, doc = run_study(args.cycles.split(","), adapt=not args.no_mu_pi, progress=progress,
                             extra=("t_ecms_map",))
    wall = time.perf_counter() - t0
    print("\n".join(table_lines(doc)))
    a = doc["average"]
    tm = a["t_ecms_map"]
    print(f"T-ECMS on the regulated shift map (gears as WL-ECMS): {tm['fuel_l_per_100km']:.2f} L/100 km, "
          f"{100 * tm['relative_to_t_ecms']:+.1f} % vs T-ECMS; per cycle "
          + ", ".join(f"{c['cycle']} {c['strategies']['t_ecms_map']['fuel_l_per_100km']:.2f}" for c in doc["cycles"]))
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


def _variant(src: Path, dst: Path, toml_edits: dict, fuel_scale: float = 1.0) -> Path:
    """A copy of the vehicle directory with ``key = value`` lines of vehicle.toml replaced and the
    fuel map scaled; the WL-ECMS tables are rebuilt for the changed maps."""
    import re
    import shutil

    from hevval.models.params import load_vehicle
    from hevval.sim.hcu.ecms import write_tables

    shutil.copytree(src, dst)
    toml = (dst / "vehicle.toml").read_text()
    for key, value in toml_edits.items():
        toml, n = re.subn(rf"^{re.escape(key)}\s*=\s*[^#\n]*", f"{key} = {value}   ", toml, flags=re.M)
        assert n == 1, key
    (dst / "vehicle.toml").write_text(toml)
    if fuel_scale != 1.0:
        import pandas as pd

        fm = pd.read_csv(dst / "engine_fuel_map.csv")
        fm["fuel_rate_g_per_s"] *= fuel_scale
        fm.to_csv(dst / "engine_fuel_map.csv", index=False)
    write_tables(load_vehicle(dst))
    return dst


def sensitivity() -> int:
    """WL-ECMS on CTCBC (own mu*, SOC-corrected at it) with one difference to the paper's bus at a time."""
    import tempfile

    from hevval.models.params import default_vehicle_dir
    from hevval.sim.cycles import load_cycle
    from hevval.sim.simulate import find_mu, setup, simulate

    src = default_vehicle_dir()
    m_g = 15230.0 * 9.81
    variants = [("reference bus", {}, 1.0),
                ("2 kW electrical auxiliaries", {"aux_power_W": 2000.0}, 1.0),
                ("rolling resistance 0.0090", {"road_load_A_N": round(m_g * 0.009, 1)}, 1.0),
                ("fuel map +5 %", {}, 1.05), ("fuel map +10 %", {}, 1.10)]
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        for i, (name, edits, scale) in enumerate(variants):
            veh = src if not (edits or scale != 1.0) else _variant(src, Path(d) / f"v{i}", edits, scale)
            # mu* bracket [2, 4.5]: at mu = 1 a bus with auxiliaries drains the pack to SOC_min, where
            # the closed loop cannot launch (the search would stop at "cannot follow")
            st = setup(str(veh)).with_params(ems_strategy=0)
            mu, _ = find_mu(load_cycle("ctcbc"), st, lo=2.0, hi=4.5)
            r = simulate("ctcbc", vehicle=st, mu=mu, record=False).summary
            print(f"  {name:<30} {r.fuel_l_per_100km_soc_corrected:6.2f} L/100 km SOC-corrected "
                  f"({r.fuel_l_per_100km:6.2f} raw, SOC {r.soc0:.3f} -> {r.soc_final:.4f}, mu* {r.mu_star:.3f})",
                  flush=True)
    print(f"paper (simulation, CTCBC): 27.6 L/100 km; wall {time.perf_counter() - t0:.0f} s; load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
