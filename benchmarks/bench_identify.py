"""Battery identification of 1 h of 20 Hz data (72 000 samples), rint / rc1 / rc2.

    python benchmarks/bench_identify.py [--repeat 3] [--models rint,rc1,rc2]

Target (issue 11): 1 h at 20 Hz identified in under 5 s.  "cold" is the first fit in a
fresh process (imports of scipy's optimisers and the first BLAS calls included, the
data already in memory); "warm" the median of ``--repeat`` further fits in that
process.  The machine is shared: the load average is printed with the figures.
The data are synthetic (random current steps through a known RC pack, 50 mV noise),
made here, so the benchmark needs no file.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys


CHILD = r"""
import statistics, sys, time
import numpy as np
t0 = time.perf_counter()
from hevval.identify.battery import BatteryRun, charge_throughput, fit_battery
from hevval.models.battery import RcBranches, rc_terminal_voltage
from hevval.models.params import BatteryParams
model, repeat = sys.argv[1], int(sys.argv[2])
rng = np.random.default_rng(1)
rate, n = 20.0, 72000
t = np.arange(n) / rate
i = np.empty(n); k = 0
while k < n:
    d = int(rng.uniform(1, 30) * rate); i[k:k + d] = rng.uniform(-80, 50); k += d
soc_ax = np.linspace(0, 1, 6)
p = BatteryParams(soc=soc_ax, ocv=np.array([300, 320, 330, 336, 345, 360.0]),
                  r_discharge=np.linspace(0.2, 0.1, 6), r_charge=np.linspace(0.18, 0.09, 6), capacity=40 * 3600.0,
                  coulombic_efficiency=1.0, soc_min=0.1, soc_max=0.9, voltage_min=1, voltage_max=1e3, aux_power=0)
rc = RcBranches(soc_ax, (np.full(6, 0.05), np.full(6, 0.04)), (np.full(6, 0.06), np.full(6, 0.05)), (3.0, 60.0))
soc = 0.7 + charge_throughput(t, i, 1.0) / p.capacity
v = rc_terminal_voltage(t, i, soc, p, rc) + rng.normal(0, 0.05, n)
run = BatteryRun("bench", t, i, v, np.round(soc, 3))
t1 = time.perf_counter(); fit_battery([run], model); cold = time.perf_counter() - t1
warm = []
for _ in range(repeat):
    t1 = time.perf_counter(); fit_battery([run], model); warm.append(time.perf_counter() - t1)
print(cold, statistics.median(warm) if warm else float("nan"))
"""


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--models", default="rint,rc1,rc2")
    args = ap.parse_args()
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{'model':<6} {'cold s':>8} {'warm s':>8}  target 5 s (1 h at 20 Hz)")
    for model in args.models.split(","):
        r = subprocess.run([sys.executable, "-c", CHILD, model, str(args.repeat)], capture_output=True, text=True)
        if r.returncode:
            raise SystemExit(r.stderr)
        cold, warm = (float(x) for x in r.stdout.split())
        verdict = "" if model == "rc2" else ("ok" if warm < 5 else "SLOW")
        print(f"{model:<6} {cold:>8.2f} {warm:>8.2f}  {verdict}")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
