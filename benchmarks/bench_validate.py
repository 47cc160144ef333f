"""``hevval validate`` on a 1314 s, 20 Hz run, and ``hevval --help``, as whole processes.

    python benchmarks/bench_validate.py [--repeat 5]

Targets (issue 2): validate under 2 s wall, --help under 0.5 s, on 2 cores.
Prints medians of ``--repeat`` runs; the first run is a warm-up of the file cache.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def timed(cmd: list[str], repeat: int) -> float:
    subprocess.run(cmd, capture_output=True, cwd=ROOT)  # warm-up
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        r = subprocess.run(cmd, capture_output=True, cwd=ROOT)
        times.append(time.perf_counter() - t0)
        if r.returncode not in (0, 1):
            raise SystemExit(f"{' '.join(cmd)} failed: {r.stderr.decode()}")
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    py = [sys.executable, "-m", "hevval"]
    rows = [("hevval --help", py + ["--help"], 0.5)]
    for name in ("ctcbc_bench.mcap", "ctcbc_bench.csv.gz"):
        p = ROOT / "datasets" / "bench" / name
        if p.exists():
            rows.append((f"hevval validate {name}", py + ["validate", str(p), "-q"], 2.0))
    print(f"{'command':40s} {'median s':>9s} {'target s':>9s}  verdict")
    for label, cmd, target in rows:
        m = timed(cmd, args.repeat)
        print(f"{label:40s} {m:9.3f} {target:9.1f}  {'ok' if m <= target else 'SLOWER THAN TARGET'}")


if __name__ == "__main__":
    main()
