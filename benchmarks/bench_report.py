"""Report generation time for a 1314 s, 20 Hz run (the shipped CTCBC bench run): HTML, Rerun, JUnit.

    python benchmarks/bench_report.py [--repeat 5] [--out DIR]

Builds the validation result once (not timed: reading, checks and drivability are not report
generation), then times each writer ``repeat`` times and prints the median, the file sizes,
and the total against the 3 s target.  Exit 1 if the total median exceeds the target or the
HTML report is 10 MB or more.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

TARGET_S = 3.0
HTML_LIMIT = 10 * 1024 * 1024


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--out", type=Path, default=None, help="keep the reports in this directory")
    args = ap.parse_args(argv)

    from hevval import ingest
    from hevval.validation.drivability_of_run import drivability_of_run
    from hevval.metrics.gates import load_gates
    from hevval.models.params import default_vehicle_dir, load_vehicle
    from hevval.report import junit, rerun
    from hevval.report import html_report as html
    from hevval.validation.pipeline import DEFAULT_GATES, validate

    run = ingest.read(ROOT / "datasets" / "bench" / "ctcbc_bench.mcap")
    result = validate(run, load_vehicle(default_vehicle_dir()), load_gates(DEFAULT_GATES))
    result.extras["drivability"] = drivability_of_run(run)
    print(f"run: {run.meta.source}, {run.duration:.0f} s at {run.rate:g} Hz, {len(run)} samples, "
          f"{len(result.checks)} checks")

    out = args.out or Path(tempfile.mkdtemp(prefix="hevval-bench-"))
    out.mkdir(parents=True, exist_ok=True)
    writers = {"html": (html, out / "report.html"), "rerun": (rerun, out / "report.rrd"),
               "junit": (junit, out / "checks.xml")}
    # one untimed round: imports (plotly, rerun) happen once per process
    for mod, path in writers.values():
        mod.write(result, path)
    total = 0.0
    for name, (mod, path) in writers.items():
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            mod.write(result, path)
            times.append(time.perf_counter() - t0)
        med = statistics.median(times)
        total += med
        print(f"{name:6s} median {med * 1000:8.1f} ms  (min {min(times) * 1000:.1f}, max {max(times) * 1000:.1f})"
              f"  {path.stat().st_size / 1e6:7.2f} MB  {path}")
    import subprocess

    code = ("import sys, time; sys.path.insert(0, %r); t0 = time.perf_counter(); "
            "import hevval.report.html_report, hevval.report.rerun, plotly.offline, rerun; "
            "print(time.perf_counter() - t0)") % str(ROOT)
    imports = float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)
    ok = total < TARGET_S and writers["html"][1].stat().st_size < HTML_LIMIT
    print(f"total  median {total * 1000:8.1f} ms  (target {TARGET_S:g} s: {'met' if total < TARGET_S else 'MISSED'}); "
          f"first-use imports of plotly and rerun in a fresh process: {imports * 1000:.0f} ms")
    print(f"HTML size {writers['html'][1].stat().st_size / 2**20:.2f} MiB (limit 10 MiB)")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
