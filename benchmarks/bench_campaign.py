"""A validation campaign against its baselines, on shipped-size runs (1313 s at 20 Hz).

    python benchmarks/bench_campaign.py [--runs 200] [--seeds 8] [--workers 2] [--dask-tasks 2000]

Makes ``--seeds`` CTCBC bench runs with ``hevval emulate`` (different seeds), and ``--runs``
paths over them (hard links; every path is its own run), all in a temporary folder, then
times the same work three ways, each from a fresh process:

1. one process validating every run in turn (``validate_file`` in a loop): the
   single-process throughput;
2. ``hevval campaign validate`` with ``--workers`` local worker processes;
3. one ``hevval validate`` process per run, one after the other (what a script does today).

Targets (issue 14): campaign >= 1.6x the throughput of (1) on 2 cores and >= 2.5x faster
than (3).  Also prints the per-run CPU time, the worker's peak memory, the results table's
size per run, and the Dask scheduler's overhead per task measured on ``--dask-tasks`` empty
tasks on a LocalCluster of ``--workers`` processes (the figures docs/campaign.md sizes a
10 000-run campaign from).  The machine's load average is printed: other work on the
machine inflates every wall time.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable


# runs a command and reports on its last line the CPU time and the peak RSS of its process tree
WRAP = textwrap.dedent("""
    import resource, subprocess, sys
    r = subprocess.run(sys.argv[1:], capture_output=True, text=True)
    u = resource.getrusage(resource.RUSAGE_CHILDREN)
    sys.stderr.write(r.stderr + f"\\n{r.returncode} {u.ru_utime + u.ru_stime} {u.ru_maxrss}\\n")
""")
PEAK_MB = [0.0]


def timed(cmd: list[str], **kw) -> tuple[float, float]:
    """(wall, CPU) of one command's process tree; its peak RSS is kept in PEAK_MB."""
    t0 = time.perf_counter()
    r = subprocess.run([PY, "-c", WRAP, *map(str, cmd)], capture_output=True, text=True, cwd=ROOT, **kw)
    wall = time.perf_counter() - t0
    code, cpu, rss = r.stderr.strip().splitlines()[-1].split()
    if int(code) not in (0, 1):
        raise SystemExit(f"{' '.join(map(str, cmd))} failed ({code}): {r.stderr.strip()[-500:]}")
    PEAK_MB[0] = max(PEAK_MB[0], int(rss) / 1024)
    return wall, float(cpu)


def make_runs(folder: Path, runs: int, seeds: int) -> list[Path]:
    src = []
    for k in range(seeds):
        p = folder / f"seed{k}.mcap"
        subprocess.run([PY, "-m", "hevval", "emulate", "--cycle", "ctcbc", "--seed", str(100 + k), "-o", str(p)],
                       check=True, capture_output=True, cwd=ROOT)
        src.append(p)
    out = []
    (folder / "runs").mkdir()
    for i in range(runs):
        q = folder / "runs" / f"run{i:04d}.mcap"
        os.link(src[i % seeds], q)
        out.append(q)
    return out


LOOP = textwrap.dedent("""
    import sys
    from hevval.validation.pipeline import validate_file
    for p in sys.argv[1:]:
        validate_file(p)
""")

DASK = textwrap.dedent("""
    import sys, time
    from distributed import Client, LocalCluster
    def noop(i):
        return i
    if __name__ == "__main__":
        n, w = int(sys.argv[1]), int(sys.argv[2])
        with LocalCluster(n_workers=w, threads_per_worker=1, processes=True, dashboard_address=None) as c, Client(c) as cl:
            cl.gather(cl.map(noop, range(50), pure=False))  # warm the workers
            t0 = time.perf_counter()
            cl.gather(cl.map(noop, range(n), pure=False))
            print((time.perf_counter() - t0) / n)
""")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--processes", type=int, default=None, help="separate processes to time (default: --runs)")
    ap.add_argument("--dask-tasks", type=int, default=2000)
    a = ap.parse_args()
    n_proc = a.processes or a.runs
    with tempfile.TemporaryDirectory(prefix="hevval-bench-campaign-") as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        runs = make_runs(tmp, a.runs, a.seeds)
        print(f"{a.runs} runs over {a.seeds} emulated CTCBC seeds made in {time.perf_counter() - t0:.1f} s; "
              f"load average {os.getloadavg()[0]:.2f}")
        loop_wall, loop_cpu = timed([PY, "-c", LOOP, *map(str, runs)])
        camp_wall, camp_cpu = timed([PY, "-m", "hevval", "campaign", "validate", str(tmp / "runs" / "*.mcap"),
                                     "-o", str(tmp / "res"), "--workers", str(a.workers)])
        peak_mb = PEAK_MB[0]
        table = sum(p.stat().st_size for p in (tmp / "res").rglob("*.parquet"))
        sep_wall = sep_cpu = 0.0
        for p in runs[:n_proc]:
            w, c = timed([PY, "-m", "hevval", "validate", str(p), "-q"])
            sep_wall += w
            sep_cpu += c
        sep_wall *= a.runs / n_proc
        sep_cpu *= a.runs / n_proc
        dask_task = None
        try:
            r = subprocess.run([PY, "-c", DASK, str(a.dask_tasks), str(a.workers)], capture_output=True, text=True,
                               check=True, cwd=tmp)
            dask_task = float(r.stdout.strip().splitlines()[-1])
        except (subprocess.CalledProcessError, ValueError, IndexError) as e:
            print(f"(dask overhead not measured: {e})")
    n = a.runs
    print(f"{'way':44s} {'wall s':>8s} {'s/run':>7s} {'CPU s/run':>9s}")
    for name, wall, cpu in (("1 one process, validate_file loop", loop_wall, loop_cpu),
                            (f"2 campaign validate --workers {a.workers}", camp_wall, camp_cpu),
                            (f"3 separate hevval validate processes" + (f" ({n_proc} timed)" if n_proc < n else ""),
                             sep_wall, sep_cpu)):
        print(f"{name:44s} {wall:8.2f} {wall / n:7.3f} {cpu / n:9.3f}")
    print(f"campaign throughput vs one process:   {loop_wall / camp_wall:5.2f}x  (target >= 1.6x)")
    print(f"campaign vs separate processes:       {sep_wall / camp_wall:5.2f}x  (target >= 2.5x)")
    print(f"single-process CPU use: {loop_cpu / loop_wall:.2f} cores (caps what {a.workers} workers can add: "
          f"{a.workers / max(loop_cpu / loop_wall, 1e-9):.2f}x)")
    print(f"peak memory of one validating process: {peak_mb:.0f} MB; results table {table / n / 1024:.1f} KiB/run")
    if dask_task is not None:
        print(f"dask LocalCluster({a.workers}) scheduler overhead: {dask_task * 1e3:.2f} ms/task")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
