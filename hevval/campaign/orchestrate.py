"""A campaign end to end: expand the runs, skip what is done, run the tasks, write the rows."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from hevval.campaign import job as _job
from hevval.campaign import results as _results
from hevval.campaign import runner
from hevval.campaign.settings import ValidateSettings, expand_runs

FLUSH_RUNS, FLUSH_SECONDS = 25, 10.0  # a part file at least this often (what Ctrl-C keeps)


@dataclass
class CampaignSummary:
    campaign_id: str
    folder: str
    total: int = 0  # runs matched
    skipped: int = 0  # already in the folder with the same hash and settings
    # by the verdict: of this campaign's runs and, for those skipped, the one stored in the folder
    passed: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)  # a gate failed (or nothing was validated)
    unreadable: list[tuple[str, str]] = field(default_factory=list)  # (run, message)
    bugs: list[tuple[str, str]] = field(default_factory=list)  # (run, message): an internal error in its task
    wall_s: float = 0.0
    interrupted: bool = False

    @property
    def ok(self) -> bool:
        return not self.failed and not self.unreadable and not self.bugs


def _sort_by_run(rows: list[dict]) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for r in rows:
        out.setdefault(r["run"], []).append(r)
    return out


def validate_campaign(patterns: list[str], settings: ValidateSettings, folder, workers: int | None = None,
                      scheduler: str | None = None, force: bool = False, progress=None,
                      job=_job.validate_job) -> CampaignSummary:
    """Validate every run matched by ``patterns`` into the results folder ``folder``.

    ``progress(done, failed, total)`` is called after each run.  Bad settings, a glob that
    matches nothing or an unusable folder raise :class:`HevvalInputError` before any task
    runs.  Ctrl-C (KeyboardInterrupt) stops the workers, keeps every finished run's rows and
    re-raises; a later campaign continues where it stopped.
    """
    from hevval.core.run import file_sha256

    settings = settings.resolved()
    _job.check_settings(settings)
    items = expand_runs(patterns)
    folder = _results.open_for_writing(folder, "validate", force=force)
    summary = CampaignSummary(campaign_id=_results.new_campaign_id(), folder=str(folder), total=len(items))
    if not force:
        done = _results.done(folder)
        todo = []
        for p in items:
            key = (p, file_sha256(p), settings.fingerprint) if "://" not in p else None
            if key in done:
                # already validated with this content and these settings: its stored verdict counts
                summary.skipped += 1
                (summary.passed if done[key] else summary.failed).append(p)
            else:
                todo.append(p)
        items = todo
    writer = _results.PartWriter(folder, summary.campaign_id, _job.COLUMNS)
    last = [time.monotonic(), 0, 0, 0]  # last flush, runs since, tasks done, tasks failed

    def on_done(item: str, rows: list[dict]) -> None:
        writer.add(rows)
        last[2] += 1
        status = {r["status"] for r in rows}
        if _job.ERROR in status and str(rows[0]["reason"]).startswith(runner.BUG):
            summary.bugs.append((item, rows[0]["reason"]))
        elif _job.ERROR in status:
            summary.unreadable.append((item, rows[0]["reason"]))
        elif rows and rows[0]["run_passed"]:
            summary.passed.append(item)
        else:
            summary.failed.append(item)
        if not (rows and rows[0]["run_passed"]):
            last[3] += 1
        last[1] += 1
        if last[1] >= FLUSH_RUNS or time.monotonic() - last[0] > FLUSH_SECONDS:
            writer.flush()
            last[:2] = [time.monotonic(), 0]
        if progress is not None:  # this campaign's tasks only (the runs already done are not counted)
            progress(last[2], last[3], len(items))

    def failed(item: str, message: str) -> list[dict]:
        return [_job.error_row(item, None, message, settings)]

    t0 = time.perf_counter()
    try:
        runner.run(items, job, settings, on_done, failed, workers=workers, scheduler=scheduler)
    except KeyboardInterrupt:
        summary.interrupted = True
        raise
    finally:
        writer.flush()
        summary.wall_s = time.perf_counter() - t0
    return summary


@dataclass
class SweepSummary:
    campaign_id: str
    folder: str
    total: int = 0
    skipped: int = 0
    done: int = 0
    refused: list[tuple[str, str]] = field(default_factory=list)  # (task, reason)
    bugs: list[tuple[str, str]] = field(default_factory=list)  # (task, message): an internal error in its task
    wall_s: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.refused and not self.bugs


def simulate_campaign(sweep_path, folder, vehicle=None, workers: int | None = None, scheduler: str | None = None,
                      force: bool = False, progress=None) -> SweepSummary:
    """Simulate every variant x cycle of the sweep file ``sweep_path`` into ``folder``."""
    import json

    from hevval.campaign import sweep as _sweep

    sw = _sweep.load_sweep(sweep_path, vehicle=vehicle)
    folder = _results.open_for_writing(folder, "simulate", force=force)
    items = sw.items()
    summary = SweepSummary(campaign_id=_results.new_campaign_id(), folder=str(folder), total=len(items))
    if not force and (folder / _results.MANIFEST).exists():
        df = _results.read_results(folder)
        if not df.empty and set(f"param.{k}" for k in sw.settings.params) <= set(df.columns):
            ok = df[(df["status"] == _sweep.OK) & (df["settings"] == sw.settings.fingerprint)]
            done = {(r["cycle"], tuple(r[f"param.{k}"] for k in sw.settings.params)) for _, r in ok.iterrows()}
            todo = []
            for it in items:
                task = json.loads(it)
                name = _row_cycle(task["cycle"])
                if (name, tuple(task["values"])) in done:
                    summary.skipped += 1
                else:
                    todo.append(it)
            items = todo
    writer = _results.PartWriter(folder, summary.campaign_id, sw.columns)

    def on_done(item, rows):
        writer.add(rows)
        summary.done += 1
        for r in rows:
            if r["status"] != _sweep.OK:
                what = f"variant {r['variant']} on {r['cycle']}"
                (summary.bugs if str(r["reason"]).startswith(runner.BUG) else summary.refused).append((what, r["reason"]))
        if summary.done % FLUSH_RUNS == 0:
            writer.flush()
        if progress is not None:
            progress(summary.done, len(summary.refused), len(items))

    def failed(item, message):
        task = json.loads(item)
        return [_sweep._row(sw.settings, task, _sweep.ERROR, message)]

    t0 = time.perf_counter()
    try:
        runner.run(items, _sweep.simulate_job, sw.settings, on_done, failed, workers=workers, scheduler=scheduler)
    finally:
        writer.flush()
        summary.wall_s = time.perf_counter() - t0
    return summary


def _row_cycle(cycle: str) -> str:
    return Path(cycle).stem if cycle.endswith(".csv") else cycle
