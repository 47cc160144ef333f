"""Gates: bounds on fit metrics that decide whether a validation passes.

A gate file is TOML, one table per check (``[default]`` applies to every check
that does not set the metric itself)::

    on_skipped = "fail"        # a gated check that could not run fails ("ignore" to let it pass)

    [default]
    r2 = { min = 0.6 }

    [battery_voltage]
    slope = [0.9, 1.1]         # [min, max]
    sdfe = { max = 6.0 }       # in the check's unit (V here)

A metric that is NaN fails its gate.  The shipped defaults live in
``datasets/gates/default.toml``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from hevval.core.errors import HevvalInputError, read_toml
from hevval.metrics.fit import NAMES, FitMetrics

PASS, FAIL, SKIP = "pass", "fail", "skipped"


@dataclass(frozen=True)
class Bound:
    check: str
    metric: str
    min: float | None
    max: float | None

    def describe(self) -> str:
        if self.min is not None and self.max is not None:
            return f"{self.min:g} <= {self.metric} <= {self.max:g}"
        return f"{self.metric} >= {self.min:g}" if self.min is not None else f"{self.metric} <= {self.max:g}"


@dataclass(frozen=True)
class GateSet:
    bounds: dict[str, dict[str, Bound]]  # check -> metric -> bound (without [default])
    default: dict[str, Bound]
    on_skipped: str = FAIL
    source: str | None = None

    def for_check(self, check: str) -> list[Bound]:
        merged = {m: Bound(check, m, b.min, b.max) for m, b in self.default.items()}
        merged.update(self.bounds.get(check, {}))
        return list(merged.values())


@dataclass(frozen=True)
class GateResult:
    check: str
    metric: str
    min: float | None
    max: float | None
    value: float | None
    status: str  # PASS, FAIL or SKIP
    message: str


def _bound(path, check: str, metric: str, spec) -> Bound:
    if metric not in NAMES:
        raise HevvalInputError(path, f"[{check}] unknown metric '{metric}' (known: {', '.join(NAMES)})")
    lo = hi = None
    if isinstance(spec, list) and len(spec) == 2:
        lo, hi = spec
    elif isinstance(spec, dict) and set(spec) <= {"min", "max"} and spec:
        lo, hi = spec.get("min"), spec.get("max")
    else:
        raise HevvalInputError(path, f"[{check}] {metric}: give [min, max] or {{ min = .., max = .. }}")
    from hevval.core.schema import number

    lo, hi = (None if v is None else number(path, f"[{check}] {metric}.{k}", v) for k, v in (("min", lo), ("max", hi)))
    if lo is not None and hi is not None and lo > hi:
        raise HevvalInputError(path, f"[{check}] {metric}: min {lo} is above max {hi}")
    return Bound(check, metric, None if lo is None else float(lo), None if hi is None else float(hi))


def load_gates(path: str | os.PathLike, known_checks: set[str] | None = None) -> GateSet:
    """Read a gate file; errors name the file and the offending table or key."""
    path = Path(path)
    doc = read_toml(path, "gate file")
    from hevval.core.schema import ANY, check_keys  # every unknown table, key or metric: exit 2, nearest named

    metrics = dict.fromkeys(NAMES)  # a bound table with a stray key: _bound names the two valid forms
    checks = {ANY: metrics} if known_checks is None else dict.fromkeys(sorted(known_checks), metrics)
    check_keys(path, {k: v for k, v in doc.items() if isinstance(v, dict)}, {"default": metrics, **checks},
               noun=("check", "metric"), hidden=("default",))
    from hevval.core.schema import close_enough  # a value where a check's table belongs: said below

    stray = {k: v for k, v in doc.items() if not isinstance(v, dict) and k != "default" and k not in checks
             and (known_checks is not None or close_enough(k, "on_skipped"))}
    check_keys(path, stray, {"on_skipped": None})
    on_skipped = doc.pop("on_skipped", FAIL)
    if on_skipped not in (FAIL, "ignore"):
        raise HevvalInputError(path, f"on_skipped must be 'fail' or 'ignore', got {on_skipped!r}")
    bounds, default = {}, {}
    for check, table in doc.items():
        if not isinstance(table, dict):
            raise HevvalInputError(path, f"'{check}' must be a table of metric bounds")
        if check != "default" and known_checks is not None and check not in known_checks:
            raise HevvalInputError(path, f"unknown check [{check}] (known: {', '.join(sorted(known_checks))})")
        parsed = {m: _bound(path, check, m, s) for m, s in table.items()}
        if check == "default":
            default = parsed
        else:
            bounds[check] = parsed
    return GateSet(bounds=bounds, default=default, on_skipped=on_skipped, source=str(path))


def evaluate(gates: GateSet, check: str, metrics: FitMetrics | None, skipped_reason: str | None = None) -> list[GateResult]:
    """Verdicts of every bound that applies to ``check``.

    ``metrics`` is None when the check was skipped: each of its gates is then
    ``skipped`` and counts as a failure unless the gate file says
    ``on_skipped = "ignore"``.
    """
    out = []
    for b in gates.for_check(check):
        if metrics is None:
            status = FAIL if gates.on_skipped == FAIL else SKIP
            out.append(GateResult(check, b.metric, b.min, b.max, None, status,
                                  f"check skipped ({skipped_reason}); gate {b.describe()} not evaluated"))
            continue
        value = getattr(metrics, b.metric)
        ok = (not math.isnan(value) and (b.min is None or value >= b.min) and (b.max is None or value <= b.max))
        msg = f"{b.metric} = {value:.6g}, gate {b.describe()}"
        if math.isnan(value) and metrics.reason:
            msg += f" ({metrics.reason})"
        out.append(GateResult(check, b.metric, b.min, b.max, value, PASS if ok else FAIL, msg))
    return out
