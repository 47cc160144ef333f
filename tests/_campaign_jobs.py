"""Validation jobs that misbehave, for the campaign runner's tests (importable by spawned workers)."""

import os
import signal
from pathlib import Path

from hevval.campaign.job import validate_job


def dies_on_marked_runs(path, settings):
    """A worker that dies (as if killed) on runs named '*die*'; on runs named '*once*' only the
    first time (a marker file beside the run records the first attempt)."""
    p = Path(path)
    if "die" in p.name:
        os._exit(9)
    if "once" in p.name:
        marker = p.with_suffix(".attempted")
        if not marker.exists():
            marker.write_text("1")
            os._exit(9)
    return validate_job(path, settings)


def interrupts_parent_on_third(path, settings):
    """Ctrl-C reaches the campaign (the parent) while this worker validates run 'r2'."""
    rows = validate_job(path, settings)
    if Path(path).stem == "r2":
        os.kill(os.getppid(), signal.SIGINT)
    return rows


def buggy_on_marked_runs(path, settings):
    """An internal error (not bad input) while validating runs named '*bug*'."""
    if "bug" in Path(path).name:
        raise ZeroDivisionError("injected")
    return validate_job(path, settings)


def blas_threads(item, settings):
    """The BLAS thread count a worker runs with (after numpy is imported there)."""
    import numpy  # noqa: F401
    from threadpoolctl import threadpool_info

    return [{"run": item, "threads": max(i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas")}]
