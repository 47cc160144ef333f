"""Run hevval commands in one process and measure each: ``python _hostile_worker.py CASES.json OUT.json``.

Each case is ``{"id", "args", "env", "warm"}``: ``warm`` (a list of argument
lists) runs first, unmeasured, so that the imports a format pulls in are not
counted; then ``args`` runs as ``hevval ARGS`` through the real entry point.
Measured per case: exit code, stdout, stderr, wall time and peak resident
memory above the resident size before the case (Linux: the peak ``VmHWM`` is
reset through ``/proc/self/clear_refs`` before each case).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import sys
import time


def _status_kib(key: str) -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    raise RuntimeError(key)


def _invoke(args: list[str]) -> tuple[object, str, str]:
    from hevval.cli import main

    out, err = io.StringIO(), io.StringIO()
    sys.argv = ["hevval", *args]
    code: object = 0
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main()
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        except BaseException as e:  # noqa: BLE001 - reported to the test as a failure
            code = f"exception {type(e).__name__}: {str(e)[:300]}"
    return code, out.getvalue(), err.getvalue()


def run(case: dict) -> dict:
    saved = {k: os.environ.get(k) for k in case.get("env", {})}
    os.environ.update(case.get("env", {}))
    try:
        for warm in case.get("warm", []):
            _invoke(warm)
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        before = _status_kib("VmRSS")
        t0 = time.perf_counter()
        code, out, err = _invoke(case["args"])
        wall = time.perf_counter() - t0
        peak = (_status_kib("VmHWM") - before) / 1024
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return {"code": code, "stdout": out[:20000], "stderr": err[:20000], "wall": wall, "peak_mib": peak}


def main() -> None:
    cases_path, out_path = sys.argv[1], sys.argv[2]  # before the cases replace sys.argv
    with open(cases_path) as f:
        cases = json.load(f)
    results = {c["id"]: run(c) for c in cases}
    with open(out_path, "w") as f:
        json.dump(results, f)


if __name__ == "__main__":
    main()
