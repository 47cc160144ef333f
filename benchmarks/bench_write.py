"""Write speed of hevval's MCAP and CSV writers against the libraries' own ways of writing.

The data is the issue's case: the HWFET simulation at 100 Hz (76 501 samples x
40 channels: 76 501 CDR messages on /run, or 688 509 JSON messages on one topic
per subsystem).  Side by side, on the same run:

* MCAP (CDR, the default) and MCAP (JSON): the mcap library's own
  ``Writer.add_message`` loop, one payload per message from an independent
  encoder (mcap-ros2-support's CDR serializer, orjson;
  :mod:`hevval.ingest._mcap_loop`, how hevval wrote before) against the bulk
  writer (:mod:`hevval.ingest._bulkwrite`); the files must be byte-identical,
  the script checks;
* CSV: pandas ``DataFrame.to_csv`` against :mod:`hevval.ingest._csvwrite`
  (byte-identical too).

Warm: medians of ``--repeat`` writes in this process.  Cold: the median of
``--repeat`` fresh processes, each importing the writer and writing once (the
imports counted); their peak resident memory is reported too.  ``--command``
also times the whole ``hevval simulate --cycle hwfet -o out.mcap|.csv`` against
``--summary`` alone (the difference is what writing costs the command).  CPU
time is given beside wall time: on a loaded machine wall time mostly measures
the queue.

    python benchmarks/bench_write.py --repeat 5 [--command]
"""

from __future__ import annotations

import argparse
import os
import pickle
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # this checkout's hevval

#: peak resident memory of this process [MB] (VmHWM; ru_maxrss after fork + exec can report the parent's)
PEAK = "lambda: int(next(x for x in open('/proc/self/status') if x.startswith('VmHWM')).split()[1]) / 1024"

CHILD = r"""
import pickle, sys, time
peak = """ + PEAK + r"""
run = pickle.load(open(sys.argv[2], "rb"))
rss0 = peak()
w0, c0 = time.perf_counter(), time.process_time()
sys.path.insert(0, sys.argv[4])
from bench_write import WRITERS
WRITERS[sys.argv[1]](run, sys.argv[3])
print(time.perf_counter() - w0, time.process_time() - c0, rss0, peak())
"""


def mcap_loop(run, path, encoding="cdr") -> None:
    """``ingest.mcap.write(run, path, encoding=...)`` done by the mcap library's add_message loop."""
    from hevval.ingest import _mcap_loop
    from hevval.ingest.mcap import channel_plan, run_streams, run_units

    streams, prefixes = run_streams(run, encoding)
    base = 0 if run.meta.start_time is None else int(round(run.meta.start_time * 1e9))
    with open(path, "wb") as f:
        _mcap_loop.write_mcap(f, streams, *channel_plan(streams, encoding, run_units(run), prefixes), base,
                              metadata={"hevval": {
                                  "source": run.meta.source or "", "sha256": run.meta.sha256 or "",
                                  "start_time_known": "false" if run.meta.start_time is None else "true"}})


def mcap_bulk(run, path, encoding="cdr") -> None:
    from hevval.ingest import mcap

    mcap.write(run, path, encoding=encoding)


def csv_pandas(run, path) -> None:
    run.to_frame().to_csv(path, index=False, float_format=None)


def csv_bulk(run, path) -> None:
    from hevval.ingest import delimited as csv

    csv.write(run, path)


WRITERS = {"mcap-loop": mcap_loop, "mcap-bulk": mcap_bulk, "csv-pandas": csv_pandas, "csv-bulk": csv_bulk,
           "json-loop": lambda run, path: mcap_loop(run, path, "json"),
           "json-bulk": lambda run, path: mcap_bulk(run, path, "json")}


def warm(name, run, path, repeat):
    walls, cpus = [], []
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        WRITERS[name](run, path)
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), statistics.median(cpus)


def cold(name, pkl, path, repeat):
    rows = []
    for _ in range(repeat):
        out = subprocess.run([sys.executable, "-c", CHILD, name, str(pkl), str(path), str(Path(__file__).parent)],
                             capture_output=True, text=True, check=True)
        rows.append([float(x) for x in out.stdout.split()])
    wall, cpu, rss0, rss1 = (statistics.median(col) for col in zip(*rows))
    return wall, cpu, rss0, rss1


RSS_WRAPPER = (
    "import atexit, runpy, sys\n"
    f"atexit.register(lambda: print('peak', ({PEAK})(), file=sys.stderr))\n"
    "sys.argv = ['hevval', *sys.argv[1:]]\n"
    "runpy.run_module('hevval', run_name='__main__')\n")


def command(args, repeat):
    """Median wall and CPU [s] and peak RSS [MB] of ``hevval simulate ...`` in a child process."""
    walls, cpus, peaks = [], [], []
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        w0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-c", RSS_WRAPPER, "simulate", "--cycle", "hwfet", "--rate", "100",
                              *args], check=True, capture_output=True, text=True)
        walls.append(time.perf_counter() - w0)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
        peaks.append(float(out.stderr.split("peak")[-1]))
    return statistics.median(walls), statistics.median(cpus), statistics.median(peaks)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--command", action="store_true", help="also time the whole simulate command")
    opts = ap.parse_args()
    from hevval.sim.simulate import simulate

    run = simulate("hwfet", rate=100.0).run
    print(f"HWFET at 100 Hz: {len(run)} samples x {len(run.names)} channels; load average "
          f"{' '.join(f'{x:.1f}' for x in os.getloadavg())}; repeat {opts.repeat}, medians")
    with tempfile.TemporaryDirectory(prefix="hevval-bench-") as d:
        d = Path(d)
        pkl = d / "run.pkl"
        pkl.write_bytes(pickle.dumps(run))
        for fmt, ref, new in (("mcap", "mcap-loop", "mcap-bulk"), ("mcap (json)", "json-loop", "json-bulk"),
                              ("csv", "csv-pandas", "csv-bulk")):
            suffix = fmt.split()[0]
            paths = {ref: d / f"ref-{ref}.{suffix}", new: d / f"new-{new}.{suffix}"}
            res = {name: warm(name, run, paths[name], opts.repeat) for name in (ref, new)}
            same = paths[ref].read_bytes() == paths[new].read_bytes()
            print(f"\n{fmt.upper()} ({paths[new].stat().st_size / 1e6:.1f} MB, byte-identical: {same})")
            print(f"  {'':10} {'warm wall':>10} {'warm CPU':>9} {'cold wall':>10} {'cold CPU':>9} {'peak RSS':>9}")
            for name in (ref, new):
                cw, cc, rss0, rss1 = cold(name, pkl, paths[name], opts.repeat)
                res[name] += (cw, cc)
                print(f"  {name:10} {res[name][0]:9.3f}s {res[name][1]:8.3f}s {cw:9.3f}s {cc:8.3f}s "
                      f"{rss1:6.0f} MB (run loaded: {rss0:.0f} MB)")
            r = [a / b for a, b in zip(res[ref], res[new])]
            print(f"  ratio {ref}/{new}: warm wall {r[0]:.1f}x, warm CPU {r[1]:.1f}x, cold wall {r[2]:.1f}x, "
                  f"cold CPU {r[3]:.1f}x")
            if not same:
                raise SystemExit(f"{fmt}: the two writers' files differ")
        if opts.command:
            print("\nhevval simulate --cycle hwfet --rate 100 (child process; write = difference to --summary alone)")
            base = command(["--summary"], opts.repeat)
            print(f"  --summary           wall {base[0]:6.2f}s  CPU {base[1]:6.2f}s  peak {base[2]:5.0f} MB")
            for label, extra in ((".mcap", ["-o", str(d / "cmd.mcap")]),
                                 (".mcap json", ["-o", str(d / "cmdj.mcap"), "--mcap-encoding", "json"]),
                                 (".csv", ["-o", str(d / "cmd.csv")])):
                w, c, p = command(["--summary", *extra], opts.repeat)
                print(f"  --summary -o {label:10}  wall {w:6.2f}s  CPU {c:6.2f}s  peak {p:5.0f} MB  "
                      f"(write: +{w - base[0]:.2f}s wall, +{c - base[1]:.2f}s CPU)")
    print(f"\nload average at the end: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
