"""One validation task: (run path, settings) -> rows of the results table.

The task is a pure function of its arguments (plus the files they name), so the same
task gives the same rows on a local worker or a Dask worker, and a re-run can be skipped
when the run's SHA-256 and the settings fingerprint are already in the table.  A run that
cannot be read is not an exception but a row carrying exactly the message
``hevval validate`` would print (exit 2), so one bad file never ends a campaign.
"""

from __future__ import annotations

import contextlib
import functools
import json
import math
import os
import tempfile

from hevval.campaign.settings import ValidateSettings

OK, SKIPPED, ERROR = "ok", "skipped", "error"

# One row per run x check x metric (the fit metrics and the check's cycle totals, whose value is
# their error in %).  Types are fixed so that partitions written by different workers and campaigns
# concatenate into one table.  The verdict is stored as ``validate`` judged it
# (hevval.validation.verdict): ``check_verdict`` per check, ``run_passed`` and ``nothing_validated``
# per run; the campaign's reports read these and never recompute them.
COLUMNS = {
    "run": "string", "sha256": "string", "start_time": "float64", "vehicle": "string", "cycle": "string",
    "check": "string", "metric": "string", "value": "float64", "gate_min": "float64", "gate_max": "float64",
    "verdict": "string", "status": "string", "reason": "string", "hevval_version": "string",
    "settings": "string", "run_meta": "string", "run_passed": "bool",
    "check_verdict": "string", "nothing_validated": "string", "measured": "float64", "simulated": "float64",
}


@functools.lru_cache(maxsize=4)
def _loaded(settings: ValidateSettings):
    """Vehicle, gates, checks and --soc0 of ``settings``, loaded once per worker process."""
    from hevval.validation.checks import select
    from hevval.validation.initial import parse_soc0
    from hevval.validation.pipeline import load_gate_set
    from hevval.models.params import load_vehicle

    checks = select(settings.checks)
    soc0 = parse_soc0(settings.soc0)
    vehicle = load_vehicle(settings.vehicle)
    gates = load_gate_set(settings.gates, settings.gates_only)
    return vehicle, gates, checks, soc0


def check_settings(settings: ValidateSettings) -> None:
    """Load the settings once in the calling process, so that bad settings are exit 2 for the
    whole campaign before any task starts (raises :class:`HevvalInputError`)."""
    _loaded(settings)


@contextlib.contextmanager
def _local(path: str):
    """A local file for ``path``; a URL (``s3://...``) is fetched through fsspec into a
    temporary file that is removed afterwards (the readers need random access)."""
    if "://" not in path:
        yield path
        return
    import fsspec

    suffix = "".join(os.path.basename(path).partition(".")[1:])
    fd, tmp = tempfile.mkstemp(suffix=suffix and "." + suffix.lstrip("."))
    try:
        with os.fdopen(fd, "wb") as out, fsspec.open(path, "rb") as src:
            for block in iter(lambda: src.read(1 << 20), b""):
                out.write(block)
        yield tmp
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


def _cycle_of(meta) -> str | None:
    for rec in (meta.extra.get("metadata") or {}).values():
        if isinstance(rec, dict) and rec.get("cycle"):
            return str(rec["cycle"])
    return meta.extra.get("cycle")


def _finite(x) -> float:
    return float("nan") if x is None else float(x)


def result_rows(path: str, result, settings: ValidateSettings) -> list[dict]:
    """Rows of one :class:`~hevval.validation.result.ValidationResult`: every metric of every check, with
    the gate bound and verdict where a gate applies to it."""
    from hevval import __version__
    from hevval.metrics.fit import NAMES

    gates = {(g.check, g.metric): g for g in result.gates}
    verdict = result.verdict
    meta = result.run.meta
    base = {"run": path, "sha256": result.sha256, "start_time": _finite(result.start_time),
            "vehicle": result.vehicle_name, "cycle": _cycle_of(meta), "hevval_version": __version__,
            "settings": settings.fingerprint, "run_passed": bool(verdict.passed),
            "nothing_validated": verdict.nothing_validated,
            "run_meta": json.dumps({k: v for k, v in meta.extra.items()}, sort_keys=True, default=str)}
    rows = []
    nan = math.nan
    for c in result.checks:
        state = verdict.checks[c.name].state if c.name in verdict.checks else None
        totals = {tot.name: tot for tot in c.totals}
        gated_totals = [g.metric for (ch, g_m), g in gates.items() if ch == c.name and g_m not in NAMES]
        names = list(NAMES) + list(dict.fromkeys(list(totals) + gated_totals))
        for m in names:
            g = gates.get((c.name, m))
            tot = totals.get(m)
            if m in NAMES:
                value = nan if c.metrics is None else float(getattr(c.metrics, m))
            else:
                value = nan if tot is None else float(tot.error_percent)
            rows.append({**base, "check": c.name, "metric": m, "value": value,
                         "gate_min": _finite(g and g.min), "gate_max": _finite(g and g.max),
                         "verdict": g.status if g else None, "status": c.status, "reason": c.reason,
                         "check_verdict": state, "measured": nan if tot is None else float(tot.measured),
                         "simulated": nan if tot is None else float(tot.simulated)})
    return rows


def error_row(path: str, sha256: str | None, message: str, settings: ValidateSettings) -> dict:
    from hevval import __version__
    nan = float("nan")
    return {"run": path, "sha256": sha256, "start_time": nan, "vehicle": None, "cycle": None, "check": None,
            "metric": None, "value": nan, "gate_min": nan, "gate_max": nan, "verdict": None, "status": ERROR,
            "reason": message, "hevval_version": __version__, "settings": settings.fingerprint, "run_meta": None,
            "run_passed": False, "check_verdict": None, "nothing_validated": None, "measured": nan, "simulated": nan}


def validate_job(path: str, settings: ValidateSettings) -> list[dict]:
    """Validate one run with ``settings`` (resolved, see :meth:`ValidateSettings.resolved`)."""
    from hevval import ingest
    from hevval.core.errors import HevvalInputError
    from hevval.validation.pipeline import validate

    try:
        with _local(path) as local:
            try:
                vehicle, gates, checks, soc0 = _loaded(settings)
                run = ingest.read(local, mapping=settings.mapping, dbc=list(settings.dbc) or None, rate=settings.rate)
                result = validate(run, vehicle, gates, checks=checks, soc0=soc0)
            except (HevvalInputError, OSError) as e:
                # the reader hashed the file already when it could read it; an error row hashes it here
                return [error_row(path, _sha256_or_none(local), _message(path, e), settings)]
    except OSError as e:  # fetching a URL into a local file failed
        return [error_row(path, None, _message(path, e), settings)]
    return result_rows(path, result, settings)


def _message(path: str, e: Exception) -> str:
    """The one line ``hevval validate`` prints for bad input ``e``."""
    from hevval.core.errors import HevvalInputError

    if isinstance(e, HevvalInputError):
        return "error: " + " ".join(str(e).split())
    return f"error: {path}: {getattr(e, 'strerror', None) or e}"


def _sha256_or_none(path: str) -> str | None:
    from hevval.core.run import file_sha256

    try:
        return file_sha256(path)
    except OSError:
        return None
