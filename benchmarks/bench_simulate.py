"""hevval's bus over HWFET at 10 ms steps against NREL FASTSim 3's hybrid over HWFET at 1 s steps.

    python benchmarks/bench_simulate.py [--repeat 15] [--processes 5]

Side by side, in one run:

* in-process, per cycle: the median of ``--repeat`` simulations after the first
  (FASTSim: ``SimDrive(veh, cyc)`` + ``walk()``; hevval: ``simulate(cycle,
  setup, mu=2.6)`` with all channels recorded, and the bare loop); the first
  hevval call (module build or load) is reported separately.  The two tools'
  runs alternate, so a change of the machine's load hits both alike;
* whole process: the median wall time of ``--processes`` fresh interpreters that
  import the package, load the vehicle and cycle and simulate once (no output
  written by either).  hevval's runs the ahead-of-time compiled loop
  (:mod:`hevval.sim.aot`, built by the first in-process call if it is not in
  the cache yet); the same with ``HEVVAL_AOT=0`` (numba's JIT and its
  start-up: import, CPU-target initialisation, cache load) is printed too.

Both tools are also timed the same way *with construction* (FASTSim: vehicle and
cycle from its resources, ``SimDrive``, ``walk()``; hevval: ``setup()`` of the vehicle
directory - a warm setup cache - and ``simulate``), and on the *same work*: FASTSim
on HWFET resampled to 10 ms steps, hevval's step (FASTSim then needs
``trace_miss_opts = "Allow"``: with its default "Error" its speed solver stops at a
10 ms trace miss).  ``--cold`` adds the fully cold first process: hevval with an
empty cache directory (the simulator is compiled), against FASTSim's first process.

FASTSim 3 is installed with ``pip install fastsim``; without it only hevval's
figures are printed.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

FASTSIM_CHILD = """
import fastsim as fsim
veh = fsim.Vehicle.from_resource("2016_TOYOTA_Prius_Two.yaml")
cyc = fsim.Cycle.from_resource("hwfet.csv")
sd = fsim.SimDrive(veh, cyc)
(sd.run if hasattr(sd, "run") else sd.walk)()
"""

HEVVAL_CHILD = """
from hevval.sim.simulate import simulate
simulate("hwfet", mu=2.6)
"""


def _process(code: str, env=None) -> tuple[float, float]:
    """Wall time and CPU time (user + system) of one fresh interpreter running ``code``."""
    import resource

    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT, env=env,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime


def fastsim_runner():
    """(facts, one) where ``one()`` times one in-process cycle: (total, run only) [s]; None without FASTSim."""
    try:
        t0 = time.perf_counter()
        import fastsim as fsim
        t_import = time.perf_counter() - t0
    except ImportError as e:
        print(f"FASTSim not available ({e}); install it with `pip install fastsim` to compare")
        return None
    veh = fsim.Vehicle.from_resource("2016_TOYOTA_Prius_Two.yaml")
    cyc = fsim.Cycle.from_resource("hwfet.csv")
    n_steps = len(cyc.to_dict()["time_seconds"]) if hasattr(cyc, "to_dict") else None
    sd = fsim.SimDrive(veh, cyc)
    go = "run" if hasattr(sd, "run") else "walk"
    getattr(sd, go)()  # warm-up

    import numpy as np

    d = cyc.to_dict()
    t = np.asarray(d["time_seconds"], float)
    t10 = np.round(np.arange(0.0, t[-1] + 1e-9, 0.01), 2)
    cyc10 = fsim.Cycle.from_dict({"time_seconds": t10.tolist(), "grade": [0.0] * t10.size,
                                  "speed_meters_per_second": np.interp(t10, t, d["speed_meters_per_second"]).tolist()})
    params = fsim.SimParams.default().to_dict()
    params["trace_miss_opts"] = "Allow"
    allow = fsim.SimParams.from_dict(params)

    def one():
        t0 = time.perf_counter()
        sd = fsim.SimDrive(veh, cyc)
        t1 = time.perf_counter()
        getattr(sd, go)()
        t2 = time.perf_counter()
        v = fsim.Vehicle.from_resource("2016_TOYOTA_Prius_Two.yaml")  # the same with construction
        getattr(fsim.SimDrive(v, fsim.Cycle.from_resource("hwfet.csv")), go)()
        return t2 - t0, t2 - t1, time.perf_counter() - t2

    def same_work():
        t0 = time.perf_counter()
        getattr(fsim.SimDrive(veh, cyc10, allow), go)()
        return time.perf_counter() - t0

    return {"version": getattr(fsim, "__version__", "?"), "import_s": t_import, "steps": n_steps,
            "same_work": same_work}, one


def hevval_runner():
    """(facts, one) where ``one()`` times one in-process cycle: (simulate, bare loop) [s]."""
    sys.path.insert(0, str(ROOT))
    t0 = time.perf_counter()
    from hevval.sim.cycles import load_cycle
    from hevval.sim.simulate import _run_compiled, setup, simulate
    t_import = time.perf_counter() - t0
    cyc = load_cycle("hwfet")
    st = setup(None, soc0=0.6, dt=0.01)
    t0 = time.perf_counter()
    res = simulate(cyc, st, mu=2.6)
    first = time.perf_counter() - t0
    from hevval.sim import aot

    compiled = aot.run_loop() is not None

    def one():
        t0 = time.perf_counter()
        simulate(cyc, st, mu=2.6)
        t1 = time.perf_counter()
        _run_compiled(st.with_params(mu_star=2.6), cyc, 1, record=True)
        t2 = time.perf_counter()
        simulate(load_cycle("hwfet"), setup(None, soc0=0.6, dt=0.01), mu=2.6)  # the same with construction
        return t1 - t0, t2 - t1, time.perf_counter() - t2

    facts = {"import_s": t_import, "first_call_s": first, "steps": int(round(cyc.duration / 0.01)) + 1,
             "channels": len(res.run.names),
             "loop": (f"ahead-of-time module {aot.module_path()}" if compiled
                      else "numba JIT (no ahead-of-time module here)")}
    return facts, one


def measure(repeat: int, processes: int, cold: bool = False):
    """Both tools' figures, their runs interleaved (one FASTSim, one hevval, ...) so that a
    change of the machine's load hits both alike."""
    fs = fastsim_runner()
    hv_facts, hv_one = hevval_runner()
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    f_runs, h_runs, f_proc, h_proc, j_proc = [], [], [], [], []
    for _ in range(repeat):
        if fs:
            f_runs.append(fs[1]())
        h_runs.append(hv_one())
    same = [fs[0]["same_work"]() for _ in range(3)] if fs else []
    cold_h = cold_f = None
    if cold:
        import tempfile

        with tempfile.TemporaryDirectory() as empty:
            cold_h = _process(HEVVAL_CHILD, dict(env, HEVVAL_CACHE_DIR=empty, NUMBA_CACHE_DIR=empty))
        cold_f = _process(FASTSIM_CHILD) if fs else None
    for _ in range(processes):
        if fs:
            f_proc.append(_process(FASTSIM_CHILD))
        h_proc.append(_process(HEVVAL_CHILD, env))
        j_proc.append(_process(HEVVAL_CHILD, dict(env, HEVVAL_AOT="0")))
    med = statistics.median
    hv = dict(hv_facts, in_process_s=med(r[0] for r in h_runs), in_process_min_s=min(r[0] for r in h_runs),
              loop_s=med(r[1] for r in h_runs), built_s=med(r[2] for r in h_runs), cold=cold_h,
              process_s=med(p[0] for p in h_proc),
              process_cpu_s=med(p[1] for p in h_proc), process_jit_s=med(p[0] for p in j_proc),
              process_jit_cpu_s=med(p[1] for p in j_proc))
    if not fs:
        return None, hv
    f = dict(fs[0], in_process_s=med(r[0] for r in f_runs), in_process_min_s=min(r[0] for r in f_runs),
             walk_s=med(r[1] for r in f_runs), built_s=med(r[2] for r in f_runs), cold=cold_f,
             same_work_s=med(same), process_s=med(p[0] for p in f_proc),
             process_cpu_s=med(p[1] for p in f_proc))
    return f, hv


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--processes", type=int, default=5)
    ap.add_argument("--cold", action="store_true", help="also the fully cold first process (hevval compiles)")
    args = ap.parse_args(argv)
    fs, hv = measure(args.repeat, args.processes, args.cold)
    print(f"\nHWFET (765 s): hevval bus at 10 ms ({hv['steps']} steps, {hv['channels']} channels recorded)"
          + (f" vs FASTSim {fs['version']} Prius hybrid at 1 s ({fs['steps'] or 766} steps)" if fs else ""))
    print(f"{'':34s}{'hevval':>12s}{'FASTSim':>12s}{'hevval/FASTSim':>16s}")

    def row(label, h, f):
        fstr = f"{f * 1e3:10.1f}ms" if f is not None else f"{'-':>12s}"
        ratio = f"{h / f:16.2f}" if f else f"{'-':>16s}"
        print(f"{label:34s}{h * 1e3:10.1f}ms{fstr}{ratio}")

    row("in-process per cycle (median)", hv["in_process_s"], fs["in_process_s"] if fs else None)
    row("in-process per cycle (best)", hv["in_process_min_s"], fs["in_process_min_s"] if fs else None)
    row("  bare loop / run() only (median)", hv["loop_s"], fs["walk_s"] if fs else None)
    row("with construction (median)", hv["built_s"], fs["built_s"] if fs else None)
    row("same work: both at 10 ms (median)", hv["in_process_s"], fs["same_work_s"] if fs else None)
    row("whole process, wall (median)", hv["process_s"], fs["process_s"] if fs else None)
    row("whole process, CPU (median)", hv["process_cpu_s"], fs["process_cpu_s"] if fs else None)
    row("  the same with HEVVAL_AOT=0 (JIT), wall", hv["process_jit_s"], fs["process_s"] if fs else None)
    row("  the same with HEVVAL_AOT=0 (JIT), CPU", hv["process_jit_cpu_s"], fs["process_cpu_s"] if fs else None)
    row("package import", hv["import_s"], fs["import_s"] if fs else None)
    if hv["cold"] is not None:
        row("fully cold first process, wall", hv["cold"][0], fs["cold"][0] if fs else None)
        row("fully cold first process, CPU", hv["cold"][1], fs["cold"][1] if fs else None)
    print(f"hevval loop: {hv['loop']}")
    print(f"hevval first call (module build or load, excluded above): {hv['first_call_s'] * 1e3:.0f} ms")
    print(f"machine load average: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores (timings are noisy above 1 per core)")
    if fs:
        ok = hv["in_process_s"] <= fs["in_process_s"] and hv["process_s"] <= fs["process_s"]
        print("hevval no slower than FASTSim on both figures: " + ("yes" if ok else "NO"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
