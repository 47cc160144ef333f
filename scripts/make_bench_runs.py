"""Make the shipped emulated bench runs in ``datasets/bench/``.

    python scripts/make_bench_runs.py

CTCBC (the main demo) as MCAP, gzip-compressed CSV, gzip-compressed candump
log with its DBC and mapping, and MF4; ECE-15 and HWFET as MCAP.  All from
seed 7, every effect of the emulated bench on (``hevval emulate``).  The same
command gives byte-identical files.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hevval.emulate.bench import emulate  # noqa: E402
from hevval.emulate.writers import write  # noqa: E402

SEED = 7
OUT = ROOT / "datasets" / "bench"
RUNS = {
    "ctcbc": ["ctcbc_bench.mcap", "ctcbc_bench.csv.gz", "ctcbc_bench.log.gz", "ctcbc_bench.mf4"],
    "ece15": ["ece15_bench.mcap"],
    "hwfet": ["hwfet_bench.mcap"],
}

if __name__ == "__main__":
    for cycle, files in RUNS.items():
        log = emulate(cycle, seed=SEED)
        for name in files:
            for p in write(log, OUT / name):
                print(f"wrote {p.relative_to(ROOT)} ({p.stat().st_size / 1e6:.2f} MB)")
