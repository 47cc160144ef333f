"""Machine-readable result: every metric, gate verdict and the provenance."""

from __future__ import annotations

import json as _json
import math
import os

from hevval.validation.result import ValidationResult
from hevval.core.run import iso_time


def _clean(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    return x


def metric_units(unit: str) -> dict[str, str]:
    """The unit of each fit metric of a check whose compared channel is in ``unit`` (SI); a cycle
    total's error (``total_*``, Table 5) is in %."""
    return {"n": "1", "slope": "1", "offset": unit, "bias": unit, "r2": "1", "sdfe": unit, "rmse": unit,
            "fit_percent": "%", "max_abs_error": unit, "lag_s": "s", "coverage": "1"}


def gate_unit(metric: str, unit: str) -> str | None:
    """The unit of a gate's bound on ``metric`` of a check in ``unit``."""
    return "%" if metric.startswith("total_") else metric_units(unit).get(metric)


def to_dict(result: ValidationResult) -> dict:
    """The result as plain JSON-able data (NaN becomes null); every metric and gate bound with its unit."""
    units = {c.name: c.unit for c in result.checks}
    return _clean({
        "hevval_version": result.hevval_version,
        # start_time: POSIX time [s] of t = 0 (after trimming to the span every channel covers)
        "input": {"path": result.source, "sha256": result.sha256, "start_time": result.start_time,
                  "start_time_iso": iso_time(result.start_time)},
        "vehicle": {"name": result.vehicle_name, "path": result.vehicle_path},
        "rate_hz": result.rate,
        "duration_s": float(result.t[-1]) if result.t.size else 0.0,
        "created": result.created,
        "passed": result.verdict.passed,
        "nothing_validated": result.verdict.nothing_validated,
        "verdict": result.verdict.as_dict(),
        "initial": [v.as_dict() for v in result.initial],
        "gates_source": result.gates_source,
        "checks": [{
            "name": c.name, "title": c.title, "status": c.status, "reason": c.reason,
            "inputs": list(c.inputs), "initial": list(c.initial), "output": c.output, "unit": c.unit,
            "equations": c.equations,
            "metrics": None if c.metrics is None else c.metrics.as_dict(),
            "metric_units": metric_units(c.unit),
            # the check's own window on the run's time axis [s] (the span of its own channels)
            "window_s": None if c.t is None or not c.t.size else [float(c.t[0]), float(c.t[-1])],
            "sampling": None if c.sampling is None else c.sampling.as_dict(),
            "not_defined": [{"what": u.what, "why": u.why} for u in c.check.undefined],
            "excluded": dict(c.excluded),
            "model_failures": [{"t0_s": a, "t1_s": b, "samples": k} for a, b, k in c.model_failures],
            "totals": [tot.as_dict() for tot in c.totals],
            "notes": list(c.notes),
            "verdict": (result.verdict.checks[c.name].state if c.name in result.verdict.checks else None),
        } for c in result.checks],
        "gates": [{"check": g.check, "metric": g.metric, "min": g.min, "max": g.max, "value": g.value,
                   "unit": gate_unit(g.metric, units.get(g.check, "1")),
                   "status": g.status, "message": g.message} for g in result.gates],
        "extras": {k: (v.as_dict() if hasattr(v, "as_dict") else v) for k, v in result.extras.items()},
    })


def dumps(result: ValidationResult) -> str:
    return _json.dumps(to_dict(result), indent=2, allow_nan=False)


def write(result: ValidationResult, path: str | os.PathLike) -> None:
    from hevval.core.atomic import write_text

    write_text(path, dumps(result) + "\n")
