"""Gates: bounds on fit metrics that decide whether a validation passes.

A gate file is TOML, one table per check (``[default]`` applies to every check
that does not set the metric itself)::

    on_skipped = "fail"        # a gated check that could not run fails ("ignore" to let it pass)

    [default]
    r2 = { min = 0.6 }

    [battery_voltage]
    slope = [0.9, 1.1]         # [min, max]
    sdfe = { max = 6.0 }       # in the check's unit (V here)

Besides the fit metrics of :mod:`hevval.metrics.fit` (``bias`` included), a gate may
bound a cycle total's relative error in % (``total_fuel = [-1.95, 1.95]``,
:mod:`hevval.metrics.totals`).  A metric that is NaN fails its gate.  The shipped
defaults live in ``datasets/gates/default.toml``; a user's gate file is merged over
them (:func:`merge`: its tables and keys replace the defaults' of the same check and
metric, the rest stay) unless ``--gates-only`` says to use it alone.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from hevval.core.errors import HevvalInputError, read_toml
from hevval.metrics.fit import NAMES as FIT_NAMES
from hevval.metrics.totals import TOTALS

#: every metric a gate may bound: the fit metrics and the cycle totals' errors [%]
NAMES = FIT_NAMES + tuple(TOTALS)

PASS, FAIL, SKIP = "pass", "fail", "skipped"


#: metrics in the signal's unit, which may be bounded relative to the run's mean measured value
RELATIVE = ("bias", "offset", "sdfe", "rmse", "max_abs_error")


@dataclass(frozen=True)
class Bound:
    check: str
    metric: str
    min: float | None
    max: float | None
    #: a bound relative to the run: |metric| <= percent / 100 x |mean of the measurement| (min, max None)
    percent: float | None = None

    def describe(self) -> str:
        if self.percent is not None:
            return f"|{self.metric}| <= {self.percent:g} % of |mean(X)|"
        if self.min is not None and self.max is not None:
            return f"{self.min:g} <= {self.metric} <= {self.max:g}"
        return f"{self.metric} >= {self.min:g}" if self.min is not None else f"{self.metric} <= {self.max:g}"

    def limits(self, mean_x: float) -> tuple[float | None, float | None]:
        """(min, max) for a run whose measurement has the mean ``mean_x`` (NaN when it is not known)."""
        if self.percent is None:
            return self.min, self.max
        half = self.percent / 100.0 * abs(mean_x) if math.isfinite(mean_x) else math.nan
        return -half, half


@dataclass(frozen=True)
class GateSet:
    bounds: dict[str, dict[str, Bound]]  # check -> metric -> bound (without [default])
    default: dict[str, Bound]
    on_skipped: str = FAIL
    source: str | None = None
    sets_on_skipped: bool = True  # the file said on_skipped (for merge)

    def for_check(self, check: str) -> list[Bound]:
        merged = {m: Bound(check, m, b.min, b.max, b.percent) for m, b in self.default.items()}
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
    from hevval.core.schema import number

    lo = hi = None
    if isinstance(spec, dict) and set(spec) == {"percent"}:
        if metric not in RELATIVE:
            raise HevvalInputError(path, f"[{check}] {metric}: a percent bound is for a metric in the signal's unit "
                                         f"({', '.join(RELATIVE)})")
        pct = number(path, f"[{check}] {metric}.percent", spec["percent"], lo=0.0)
        return Bound(check, metric, None, None, float(pct))
    if isinstance(spec, list) and len(spec) == 2:
        lo, hi = spec
    elif isinstance(spec, dict) and set(spec) <= {"min", "max"} and spec:
        lo, hi = spec.get("min"), spec.get("max")
    else:
        raise HevvalInputError(path, f"[{check}] {metric}: give [min, max], {{ min = .., max = .. }} or "
                                     "{ percent = .. } (of the mean measured value)")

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
    sets = "on_skipped" in doc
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
    return GateSet(bounds=bounds, default=default, on_skipped=on_skipped, source=str(path), sets_on_skipped=sets)


def merge(base: GateSet, user: GateSet) -> GateSet:
    """``user``'s gates over ``base``'s: a check's metric bound in ``user`` replaces ``base``'s
    bound of that metric, every other bound of ``base`` stays; ``[default]`` merges the same way,
    and ``user``'s ``on_skipped`` wins when it sets one."""
    bounds = {c: dict(b) for c, b in base.bounds.items()}
    for c, b in user.bounds.items():
        bounds.setdefault(c, {}).update(b)
    default = {**base.default, **user.default}
    on_skipped = user.on_skipped if user.sets_on_skipped else base.on_skipped
    return GateSet(bounds=bounds, default=default, on_skipped=on_skipped,
                   source=f"{base.source} + {user.source}", sets_on_skipped=base.sets_on_skipped or user.sets_on_skipped)


def _value(metrics, metric: str) -> float:
    if isinstance(metrics, dict):
        v = metrics.get(metric)
    else:
        v = getattr(metrics, metric, None)
    return math.nan if v is None else float(v)


def evaluate(gates: GateSet, check: str, metrics, skipped_reason: str | None = None,
             reason: str | None = None) -> list[GateResult]:
    """Verdicts of every bound that applies to ``check``.

    ``metrics`` is a :class:`~hevval.metrics.fit.FitMetrics` or a mapping of metric name to
    value (fit metrics and totals); a metric it lacks is NaN and fails.  ``metrics`` is None
    when the check was skipped: each of its gates is then ``skipped`` and counts as a
    failure unless the gate file says ``on_skipped = "ignore"``.  ``reason`` (default: the
    fit's) is added to the message of a NaN metric.
    """
    out = []
    if reason is None and metrics is not None and not isinstance(metrics, dict):
        reason = metrics.reason
    for b in gates.for_check(check):
        if metrics is None:
            status = FAIL if gates.on_skipped == FAIL else SKIP
            out.append(GateResult(check, b.metric, b.min, b.max, None, status,
                                  f"check skipped ({skipped_reason}); gate {b.describe()} not evaluated"))
            continue
        value = _value(metrics, b.metric)
        lo, hi = b.limits(_value(metrics, "mean_x"))
        ok = (not math.isnan(value) and (lo is None or value >= lo) and (hi is None or value <= hi))
        unit = " %" if b.metric in TOTALS else ""
        msg = f"{b.metric} = {value:.6g}{unit}, gate {b.describe()}{unit}"
        if b.percent is not None:
            msg += f" = {hi:.6g}"
        if math.isnan(value) and reason:
            msg += f" ({reason})"
        out.append(GateResult(check, b.metric, lo, hi, value, PASS if ok else FAIL, msg))
    return out
