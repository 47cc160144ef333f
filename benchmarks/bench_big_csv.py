"""``hevval validate`` on a CSV of 10 million rows, as a whole process.

    python benchmarks/bench_big_csv.py [--rows 10000000] [--keep DIR]

Targets (issue 10, item 2): under 15 s wall and under 1.5 GB peak resident,
and peak memory within 3x the decoded data plus a constant (the constant is
measured: the peak of validating a 1000-row file of the same layout).
The file (t + 5 channels at 20 Hz: battery current, voltage and SOC, motor
torque and speed, so three checks run) is generated first and not timed.
Prints wall time, CPU time (user + system) and peak RSS of the child, and
the load average (the machine may be shared).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def make_csv(path: Path, rows: int) -> int:
    """A native-layout CSV of ``rows`` samples at 20 Hz; returns the decoded size [bytes]."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    rng = np.random.default_rng(0)
    t = np.arange(rows) / 20.0
    current = 100 * np.sin(t / 30.0) + rng.normal(0, 5, rows)  # A, + = discharge
    soc = 0.6 - np.cumsum(current) / 20.0 / (3600 * 60.0)  # 60 Ah
    soc = 0.5 + 0.2 * np.sin(t / 5000.0) + 0 * soc
    voltage = 620 + 100 * (soc - 0.5) - 0.1 * current
    speed = np.abs(200 * np.sin(t / 40.0))  # rad/s
    torque = 400 * np.sin(t / 17.0)
    cols = {"t": t, "battery.current": current, "battery.voltage": voltage, "battery.soc": soc,
            "motor.speed": speed, "motor.torque": torque}
    pacsv.write_csv(pa.table(cols), path)
    return 8 * rows * len(cols)


def run(cmd: list[str]) -> tuple[float, float, float, int]:
    """(wall s, CPU s, peak RSS MiB, exit code) of one child process."""
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    err = p.stderr.read().decode()
    p.stderr.close()
    code = os.waitstatus_to_exitcode(status)
    if code not in (0, 1):
        raise SystemExit(f"{' '.join(cmd)} exit {code}: {err}")
    return wall, ru.ru_utime + ru.ru_stime, ru.ru_maxrss / 1024, code


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rows", type=int, default=10_000_000)
    ap.add_argument("--keep", type=Path, help="folder to keep (and reuse) the generated CSV in")
    args = ap.parse_args()
    folder = args.keep or Path(tempfile.mkdtemp(prefix="hevval-bench-"))
    folder.mkdir(exist_ok=True)
    big, small = folder / f"big_{args.rows}.csv", folder / "small_1000.csv"
    decoded = 8 * args.rows * 6
    if not big.exists():
        t0 = time.perf_counter()
        decoded = make_csv(big, args.rows)
        print(f"generated {big} ({big.stat().st_size / 1e6:.0f} MB) in {time.perf_counter() - t0:.1f} s")
    if not small.exists():
        make_csv(small, 1000)
    py = [sys.executable, "-m", "hevval", "validate", "-q"]
    _, _, base_rss, _ = run(py + [str(small)])
    wall, cpu, rss, code = run(py + [str(big)])
    load = os.getloadavg()
    print(f"rows {args.rows}, file {big.stat().st_size / 1e6:.0f} MB, decoded {decoded / 2**20:.0f} MiB")
    print(f"validate: wall {wall:.2f} s, CPU {cpu:.2f} s, peak RSS {rss:.0f} MiB, exit {code} "
          f"(targets: < 15 s, < 1536 MiB)")
    print(f"constant (1000-row file): {base_rss:.0f} MiB; (peak - constant) / decoded = "
          f"{(rss - base_rss) / (decoded / 2**20):.2f} (target <= 3)")
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    if args.keep is None:
        for f in (big, small):
            f.unlink()
        folder.rmdir()


if __name__ == "__main__":
    main()
