"""Running a campaign's tasks: a local pool of worker processes or a Dask cluster.

Both executors take the same tasks, ``job(item, settings) -> rows``, and report each finished
task through ``on_done(item, rows)`` in completion order; the caller writes the rows.

Local pool: one single-process executor per worker, so a worker that dies (killed by the
OOM killer, a segfault in a native library) costs only the task it was running: that task is
retried once on a fresh worker and then recorded as failed, while the other workers go on.
Each worker process loads the vehicle and the gates once (:func:`hevval.campaign.job._loaded`)
and keeps its imports, which is where a campaign beats one ``hevval validate`` per run.

Dask: ``scheduler`` is the address of a running scheduler (``tcp://host:8786``) or
``"local"`` for a :class:`distributed.LocalCluster` of ``workers`` processes made here.  Tasks
are submitted with ``retries=1``; a task whose worker dies is rescheduled by the scheduler
up to its ``distributed.scheduler.allowed-failures`` (set to 1 for the local cluster made
here; a remote scheduler keeps its own setting) and then recorded as failed.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Callable

BUG = "hevval hit a bug"  # how a failure row caused by an internal error starts

Job = Callable[[str, object], list[dict]]
Failed = Callable[[str, str], list[dict]]  # (item, message) -> rows recording the failure


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


def _share_cores(threads: int) -> None:
    """Worker initializer: at most ``threads`` threads for BLAS/OpenMP/numba in this worker, so
    that N workers on N cores do not each start a thread per core and fight over them (a
    variable the user set is kept).  Runs before the worker imports numpy."""
    for var in _THREAD_VARS:
        os.environ.setdefault(var, str(threads))


def _executor(threads: int):
    import multiprocessing

    # spawn: a worker starts from a clean interpreter (no inherited threads or locks of the
    # parent's progress bar or Dask client); its imports are paid once per worker
    return ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_share_cores, initargs=(threads,))


def run_local(items: list[str], job: Job, settings, on_done, failed: Failed, workers: int | None = None,
              retries: int = 1) -> None:
    """Run ``job(item, settings)`` for every item on ``workers`` local processes."""
    workers = max(1, min(workers or default_workers(), len(items) or 1))
    threads = max(1, default_workers() // workers)
    queue = list(reversed(items))
    attempts: dict[str, int] = {}
    slots = [_executor(threads) for _ in range(workers)]
    running: dict = {}  # future -> (slot index, item)
    try:
        while queue or running:
            for i, ex in enumerate(slots):
                if queue and all(s != i for s, _ in running.values()):
                    item = queue.pop()
                    running[ex.submit(job, item, settings)] = (i, item)
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in finished:
                i, item = running.pop(fut)
                try:
                    rows = fut.result()
                except BrokenProcessPool:
                    slots[i].shutdown(wait=False, cancel_futures=True)
                    slots[i] = _executor(threads)
                    attempts[item] = attempts.get(item, 0) + 1
                    if attempts[item] <= retries:
                        queue.append(item)
                        continue
                    rows = failed(item, f"error: {item}: the worker process died while validating it "
                                        f"({attempts[item]} attempts)")
                except Exception as e:  # a bug in a task is that task's failure, not the campaign's
                    rows = failed(item, f"{BUG} on {item}: {type(e).__name__}: {e}")
                on_done(item, rows)
    finally:
        for ex in slots:
            _kill(ex)


def _kill(ex: ProcessPoolExecutor) -> None:
    """Stop a worker now (Ctrl-C must not wait for a run in progress to finish)."""
    procs = list(getattr(ex, "_processes", {}).values())
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=5)


def run_dask(items: list[str], job: Job, settings, on_done, failed: Failed, scheduler: str,
             workers: int | None = None, retries: int = 1) -> None:
    """Run ``job(item, settings)`` for every item on a Dask cluster (see the module docstring)."""
    try:
        import dask
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        from hevval.core.errors import HevvalInputError

        raise HevvalInputError(None, "--scheduler needs Dask: install hevval[dask]") from None
    cluster = None
    with dask.config.set({"distributed.scheduler.allowed-failures": retries,
                          "distributed.scheduler.worker-saturation": 1.0}):
        if scheduler == "local":
            cluster = LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1,
                                   processes=True, dashboard_address=None)
            client = Client(cluster)
        else:
            client = Client(scheduler, timeout="20s")
        try:
            futures = {client.submit(job, item, settings, pure=False, retries=retries): item for item in items}
            for fut in as_completed(futures):
                item = futures[fut]
                try:
                    rows = fut.result()
                except Exception as e:  # KilledWorker after the allowed failures, or a bug in the task
                    name = type(e).__name__
                    rows = failed(item, f"error: {item}: the worker process died while validating it"
                                  if name == "KilledWorker" else f"{BUG} on {item}: {name}: {e}")
                on_done(item, rows)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


def run(items, job: Job, settings, on_done, failed: Failed, workers: int | None = None,
        scheduler: str | None = None) -> float:
    """Run every task on the local pool (``scheduler`` None) or on Dask; returns the wall time [s]."""
    t0 = time.perf_counter()
    if scheduler:
        run_dask(list(items), job, settings, on_done, failed, scheduler, workers)
    else:
        run_local(list(items), job, settings, on_done, failed, workers)
    return time.perf_counter() - t0
