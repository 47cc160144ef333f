"""``hevval simulate --cycle hwfet -o out.mcap`` as a whole process against FASTSim 3's whole HWFET process.

    python benchmarks/bench_simulate_output.py [--repeat 7]

Side by side, in one run, each a fresh interpreter timed from the outside (wall and CPU =
user + system of the child), the runs interleaved round by round so that a change of the
machine's load hits every case alike:

* FASTSim 3: import, the Prius from its resources, HWFET, ``SimDrive`` and ``walk()``
  (the baseline of ``benchmarks/bench_simulate.py``; it writes nothing);
* ``hevval simulate --cycle hwfet -o out.mcap`` (CDR, the default: HWFET at 100 Hz, 76 501
  samples x 40 channels), the same with ``--mcap-encoding json`` (how hevval wrote before),
  ``-o out.parquet``, and ``--summary`` alone (no file: what the rest costs).

Printed: medians, the ratio of each to FASTSim's (goal for ``-o out.mcap``: <= 1.0), the load
average before and after.  hevval runs its ahead-of-time compiled simulator from the cache; the
first process builds it if the cache is empty (that one is not timed: a warm-up round runs first).
FASTSim 3 is installed with ``pip install fastsim``; without it only hevval's figures are printed.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_simulate import FASTSIM_CHILD  # noqa: E402  the same baseline process


def _child(argv: list[str], cwd: Path) -> tuple[float, float]:
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(argv, check=True, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="rounds (each runs every case once)")
    opts = ap.parse_args()
    hevval = [sys.executable, "-m", "hevval"]
    try:
        import fastsim  # noqa: F401

        have_fastsim = True
    except ImportError as e:
        print(f"FASTSim not available ({e}); install it with `pip install fastsim` to compare")
        have_fastsim = False
    with tempfile.TemporaryDirectory(prefix="hevval-bench-") as d:
        d = Path(d)
        cases = {
            "hevval -o out.mcap": [*hevval, "simulate", "--cycle", "hwfet", "-o", str(d / "out.mcap")],
            "hevval -o out.mcap (json)": [*hevval, "simulate", "--cycle", "hwfet", "--mcap-encoding", "json",
                                          "-o", str(d / "outj.mcap")],
            "hevval -o out.parquet": [*hevval, "simulate", "--cycle", "hwfet", "-o", str(d / "out.parquet")],
            "hevval --summary": [*hevval, "simulate", "--cycle", "hwfet", "--summary"],
        }
        if have_fastsim:
            cases = {"FASTSim 3 (Prius, HWFET)": [sys.executable, "-c", FASTSIM_CHILD], **cases}
        load0 = os.getloadavg()
        for argv in cases.values():  # warm-up: the simulator cache, the page cache, FASTSim's resources
            _child(argv, ROOT)
        times: dict = {name: [] for name in cases}
        for _ in range(opts.repeat):
            for name, argv in cases.items():
                times[name].append(_child(argv, ROOT))
        size = (d / "out.mcap").stat().st_size / 1e6
        load1 = os.getloadavg()
    print(f"whole processes, {opts.repeat} interleaved rounds, medians; load average before "
          f"{' '.join(f'{x:.1f}' for x in load0)}, after {' '.join(f'{x:.1f}' for x in load1)} "
          f"(on {os.cpu_count()} cores)")
    print(f"out.mcap: {size:.1f} MB")
    base = None
    print(f"  {'':28} {'wall':>7} {'CPU':>7}   ratio to FASTSim (wall, CPU)")
    for name, rows in times.items():
        wall = statistics.median(w for w, _ in rows)
        cpu = statistics.median(c for _, c in rows)
        if base is None and have_fastsim:
            base = (wall, cpu)
        ratio = f"{wall / base[0]:.2f}x, {cpu / base[1]:.2f}x" if base else ""
        print(f"  {name:28} {wall:6.2f}s {cpu:6.2f}s   {ratio}")
    if base:
        w = statistics.median(x for x, _ in times["hevval -o out.mcap"]) / base[0]
        print(f"\nsimulate -o out.mcap / FASTSim whole process: {w:.2f}x wall (goal <= 1.0)")


if __name__ == "__main__":
    main()
