"""Long fuzzing runs of every reader (issue 10, item 6).

    python benchmarks/fuzz.py [--minutes 3] [--seed 1] [--targets mcap,csv,...] [--out DIR]

Round-robin over the targets of ``tests/_fuzz_targets.py`` (the same ones the
CI test runs briefly): each iteration mutates a seed file and feeds it to
hevval; any exception other than a bad-input error is a crash.  Crashing
inputs are saved as ``OUT/<target>/<sha1>.bin`` (default
``fuzz-crashes/``, not committed; copy the small ones to
``tests/data/fuzz-regressions/<target>/`` once fixed, where a test replays
them).  Prints iterations and crashes per target, and the load average.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import sys
import tempfile
import time
import traceback
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import _fuzz_targets as F  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=3.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--targets", default=",".join(F.TARGETS))
    ap.add_argument("--out", type=Path, default=Path("fuzz-crashes"))
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    targets = args.targets.split(",")
    rng = np.random.default_rng(args.seed)
    iters = dict.fromkeys(targets, 0)
    crashes: dict[str, list[str]] = {t: [] for t in targets}
    seen: set[str] = set()
    end = time.monotonic() + 60 * args.minutes
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="hevval-fuzz-") as work:
        while time.monotonic() < end:
            for target in targets:
                seeds = F.seeds(target)
                data = F.mutate(rng, seeds[int(rng.integers(0, len(seeds)))])
                iters[target] += 1
                try:
                    F.run(target, data, work)
                except Exception as e:  # noqa: BLE001 - a crash: record and go on
                    where = traceback.extract_tb(e.__traceback__)[-1]
                    key = f"{target}:{type(e).__name__}:{where.filename}:{where.lineno}"
                    digest = hashlib.sha1(data).hexdigest()[:16]
                    if key not in seen:
                        seen.add(key)
                        d = args.out / target
                        d.mkdir(parents=True, exist_ok=True)
                        (d / f"{digest}.bin").write_bytes(data)
                        print(f"crash {key}: {str(e)[:200]} -> {d / (digest + '.bin')}", flush=True)
                    crashes[target].append(key)
    wall = time.monotonic() - t0
    print(f"\n{'target':10s} {'iterations':>10s} {'crashes':>8s} {'distinct':>8s}")
    for t in targets:
        print(f"{t:10s} {iters[t]:10d} {len(crashes[t]):8d} {len(set(crashes[t])):8d}")
    print(f"total {sum(iters.values())} iterations in {wall:.0f} s, seed {args.seed}, "
          f"{len(seen)} distinct crash sites; load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
