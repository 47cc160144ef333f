"""The validation orchestrator: run the checks of Table 2 on a run, score them,
apply the gates.  ``validate_file`` is what ``hevval validate`` calls."""

from __future__ import annotations

import datetime as _dt
import math
import os
from dataclasses import replace
from pathlib import Path
from typing import Iterable

import numpy as np

from hevval import __version__
from hevval.core.channels import unit_of
from hevval.validation.checks import CHECKS, Check, Inputs, TotalsInput
from hevval.core import resources
from hevval.metrics import gates as _gates
from hevval.metrics.fit import fit_metrics, masked_lag_seconds
from hevval.models.params import Vehicle, default_vehicle_dir, load_vehicle
from hevval.validation.result import OK, SKIPPED, CheckResult, Sampling, ValidationResult
from hevval.core.run import DEFAULT_RATE, Run

DEFAULT_GATES = resources.default_gates()


#: a stretch of a check's window between gaps of its inputs is scored when it holds at least this
#: many grid samples (a model restarted on fewer says nothing)
MIN_SEGMENT = 3
#: an output whose median logged rate is below this share of the grid's is scored at its logged
#: instants, not at the grid's interpolated points (10 % below: clock drift and jitter are not sparseness)
SPARSE_BELOW = 0.9


def _runs_of(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index ranges where ``mask`` is True."""
    if not mask.any():
        return []
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def _ranges(t: np.ndarray, mask: np.ndarray, offset: float) -> tuple:
    """(t0, t1, samples) of each run of ``mask`` over times ``t`` [s], shifted by ``offset``."""
    return tuple((float(t[a]) + offset, float(t[b - 1]) + offset, int(b - a)) for a, b in _runs_of(mask))


def _skip(base: dict, reason: str) -> CheckResult:
    return CheckResult(**base, status=SKIPPED, reason=reason)


def run_check(check: Check, run: Run, vehicle: Vehicle, given: dict[str, float] | None = None,
              soc0: float | str | None = None) -> CheckResult:
    """One check: its model driven by the measured inputs (and the initial values in ``given``,
    by channel), scored against the measured output.  Skipped, with the reason, when the
    vehicle lacks a section the check needs or the run a channel.  ``soc0`` is what ``--soc0``
    asked for (None: nothing): the reason never names an initial SOC as missing when it was
    given, and suggests ``--soc0`` when it was not.

    The check runs on its own window: the run made by its own channels alone
    (:meth:`Run.subset`), so another channel of the log never changes its score.  Samples
    are left out of the score, and counted in ``excluded``, where the check declares its
    model undefined (:attr:`Check.undefined`), where an input or the output was not
    measured (a gap, :func:`hevval.core.run.gap_limit`); the model restarts after a gap of
    its inputs from the measured initial values there.  A NaN from the model anywhere else is
    a model failure: it lowers the coverage and is listed in ``model_failures``.  An output
    logged sparser than the grid is scored at its logged instants (the simulation
    interpolated there), so ``n`` counts measurements, not grid points.
    """
    base = dict(check=check, unit=unit_of(check.output) or "")
    absent = vehicle.missing(check.needs)
    if absent:
        return _skip(base, "vehicle has no " + ", ".join(f"[{s}]" for s in absent))
    names = check.channels_needed(given)
    missing = run.missing(names)
    if missing:
        initial_only = [n for n in missing if n in check.initial and n not in check.inputs and n != check.output]
        if soc0 is not None:  # asked for: the initial value is not what is missing
            missing = [n for n in missing if n not in initial_only]
            reason = "missing channel(s): " + ", ".join(missing) if missing else ""
            if initial_only:
                reason += ("; " if reason else "") + ("--soc0 ocv needs battery.voltage and battery.current at t = 0"
                                                      if soc0 == "ocv" else "--soc0 could not be applied")
        else:
            reason = "missing channel(s): " + ", ".join(missing)
            if initial_only:
                reason += f" (only its value at t = 0: give it with --soc0 VALUE or --soc0 ocv)"
        return CheckResult(**base, status=SKIPPED, reason=reason)
    from hevval.core.errors import HevvalInputError

    try:
        cr = run.subset(names)
    except HevvalInputError as e:
        return _skip(base, f"its channels do not share a span of time ({e.what})")
    rate = cr.grid_rate
    n = len(cr)
    offset = cr.offset_in(run)
    given_init = {k: v for k, v in (given or {}).items() if k in check.initial}
    measured_in = np.ones(n, dtype=bool)
    for name in check.inputs:
        measured_in &= np.isfinite(cr[name])
    sim = np.full(n, np.nan)
    undefined = {u.what: np.zeros(n, dtype=bool) for u in check.undefined}
    scored_in = np.zeros(n, dtype=bool)  # grid samples the model ran on
    notes = []
    for a, b in _runs_of(measured_in):
        if b - a < MIN_SEGMENT:
            continue
        seg = cr.take(np.arange(a, b))
        init = given_init if a == 0 else {}
        unknown = [k for k in check.initial if k not in init and not np.isfinite(cr[k][a]) if k in cr]
        unknown += [k for k in check.initial if k not in init and k not in cr]
        if unknown:
            notes.append(f"{b - a} samples from t = {cr.t[a] + offset:.6g} s not scored: no measured "
                         f"{', '.join(unknown)} to start the model from")
            continue
        if a > 0:
            notes.append(f"model restarted after an input gap at t = {cr.t[a] + offset:.6g} s from the measured "
                         + (", ".join(check.initial) if check.initial else "inputs"))
        x = Inputs(seg, check.inputs, check.initial, init, rate=rate)
        sim[a:b] = np.asarray(check.model(x, vehicle), dtype=float)
        for u in check.undefined:
            undefined[u.what][a:b] = np.asarray(u.where(x), dtype=bool)
        scored_in[a:b] = True
    exp = np.asarray(cr[check.output], dtype=float)
    any_undefined = np.zeros(n, dtype=bool)
    for m in undefined.values():
        any_undefined |= m
    out_measured = np.isfinite(exp)
    included = scored_in & ~any_undefined & out_measured
    excluded = {f"not defined: {k}": int(np.count_nonzero(m & scored_in & out_measured)) for k, m in undefined.items()}
    excluded["input not measured"] = int(np.count_nonzero(~scored_in & out_measured))
    excluded["output not measured"] = int(np.count_nonzero(~out_measured))
    excluded = {k: v for k, v in excluded.items() if v}

    n_out = cr.native_count(check.output, float(cr.t[0]), float(cr.t[-1]))
    out_hz = cr.native_rate(check.output)
    # logged at a lower rate than the grid (a 20 Hz channel that lost frames is not: its median rate is 20 Hz)
    sparse = cr.native is not None and out_hz < SPARSE_BELOW * rate and n_out < n
    sampling = Sampling(grid_hz=rate, output_hz=out_hz, output_samples=n_out, grid_samples=n,
                        at_measured_instants=sparse,
                        inputs_hz={k: cr.native_rate(k) for k in check.inputs})
    x_grid = np.where(included, exp, np.nan)
    points = None
    if not sparse:
        metrics = fit_metrics(x_grid, sim, dt=1.0 / rate)
        failures = _ranges(cr.t, included & ~np.isfinite(sim), offset)
    else:
        ts, vs = cr.native_samples(check.output)
        inside = (ts >= cr.t[0] - 1e-9) & (ts <= cr.t[-1] + 1e-9)
        ts, vs = ts[inside], vs[inside]
        pos = np.clip(ts * rate, 0, n - 1)
        i0 = np.clip(np.floor(pos + 1e-9).astype(int), 0, n - 1)
        i1 = np.clip(i0 + 1, 0, n - 1)
        w = np.clip(pos - i0, 0.0, 1.0)
        on_point = w < 1e-9
        ok_at = included[i0] & (on_point | included[i1])
        with np.errstate(invalid="ignore"):
            sim_at = np.where(on_point, sim[i0], (1 - w) * sim[i0] + w * sim[i1])
        exp_at = np.where(ok_at, vs, np.nan)
        metrics = fit_metrics(exp_at, sim_at)  # no uniform spacing: the lag is taken on the grid below
        lag = masked_lag_seconds(x_grid, np.where(included, sim, np.nan), 1.0 / rate)
        reason = metrics.reason
        if math.isnan(lag) and reason is None:
            reason = "no lag: no shift within the search window correlates the series"
        elif reason and "no sample period" in reason:
            reason = None
        metrics = replace(metrics, lag_s=lag if metrics.n >= 3 and not math.isnan(metrics.slope) else math.nan,
                          reason=reason)
        notes.append(f"scored at the {int(np.count_nonzero(ok_at))} logged instants of {check.output} "
                     f"({sampling.output_hz:.3g} Hz, the grid {rate:g} Hz: upsampling x{sampling.upsampling:.3g}); "
                     "the lag from the interpolated output")
        failures = _ranges(ts, ok_at & ~np.isfinite(sim_at), offset)
        points = (ts + offset, exp_at, sim_at)
    totals = ()
    if check.totals is not None and metrics.n >= 1:
        ok = included & np.isfinite(sim)

        def context(name: str):
            return _context(run, cr, name)

        x_all = Inputs(cr, check.inputs, check.initial, given_init, rate=rate)
        totals = tuple(check.totals(TotalsInput(cr.t, exp, sim, ok, x_all, vehicle, context)))
    return CheckResult(**base, status=OK, experiment=exp, simulation=sim, metrics=metrics, t=cr.t + offset,
                       sampling=sampling, excluded=excluded, model_failures=failures, totals=totals, points=points,
                       notes=tuple(notes), scored=included)


def _context(run: Run, cr: Run, name: str) -> np.ndarray | None:
    """Channel ``name`` of ``run`` at the grid instants of the check run ``cr`` (NaN where it was not
    logged), for totals that need a channel the check does not read (distance for L/100 km)."""
    if name not in run:
        return None
    if name in cr:
        return cr[name]
    ts, vs = run.native_samples(name)
    tq = cr.t + cr.offset_in(run)
    out = np.interp(tq, ts, vs)
    out[(tq < ts[0] - 1e-9) | (tq > ts[-1] + 1e-9)] = np.nan
    return out


def validate(run: Run, vehicle: Vehicle, gates: _gates.GateSet | None = None,
             checks: tuple[Check, ...] = CHECKS, soc0: float | str | None = None) -> ValidationResult:
    """Validate ``run`` against the subsystem models of ``vehicle``; gates optional.

    Only ``checks`` run, and only their gates are evaluated (``--checks``).
    ``soc0``: the SOC at t = 0 instead of the measured one, a number or
    ``"ocv"`` (:func:`hevval.validation.initial.resolve_soc0`).
    """
    from hevval.validation.initial import resolve_soc0

    given = [v for v in (resolve_soc0(soc0, run, vehicle),) if v is not None]
    results = [run_check(c, run, vehicle, {v.channel: v.value for v in given}, soc0) for c in checks]
    verdicts = []
    if gates is not None:
        for r in results:
            verdicts += _gates.evaluate(gates, r.name, r.values if r.status == OK else None, r.reason,
                                        reason=None if r.metrics is None else r.metrics.reason)
    extras = {}
    if "vehicle.speed" in run and len(run) >= 3:  # the drivability figures (Fig. 17)
        from hevval.validation.drivability_of_run import drivability_of_run

        extras["drivability"] = drivability_of_run(run)
    return ValidationResult(
        source=run.meta.source, sha256=run.meta.sha256, start_time=run.meta.start_time,
        hevval_version=__version__, vehicle_name=vehicle.name, vehicle_path=vehicle.path,
        rate=run.rate, created=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        t=run.t, checks=results, gates=verdicts, gates_source=None if gates is None else gates.source, run=run,
        extras=extras, initial=tuple(given))


def load_gate_set(gates_path=None, gates_only: bool = False) -> _gates.GateSet:
    """The gates a validation applies: the shipped defaults (``datasets/gates/default.toml``), with
    the user's file ``gates_path`` merged over them (:func:`hevval.metrics.gates.merge`: the user's
    bounds replace the defaults' of the same check and metric, every other default stays), or the
    user's file alone with ``gates_only``."""
    known = {c.name for c in CHECKS}
    if gates_path is None:
        if gates_only:
            from hevval.core.errors import HevvalInputError

            raise HevvalInputError(None, "--gates-only needs --gates FILE")
        return _gates.load_gates(DEFAULT_GATES, known)
    user = _gates.load_gates(gates_path, known)
    if gates_only or Path(gates_path).resolve() == Path(DEFAULT_GATES).resolve():
        return user
    return _gates.merge(_gates.load_gates(DEFAULT_GATES, known), user)


def validate_file(path: str | os.PathLike, mapping=None, dbc=None, vehicle_dir=None, gates_path=None,
                  rate: float = DEFAULT_RATE, checks: str | Iterable[str] | None = None,
                  soc0: float | str | None = None, gates_only: bool = False) -> ValidationResult:
    """Read ``path`` (any supported format), validate it, apply the shipped gates
    (``datasets/gates/default.toml``) with ``gates_path`` merged over them, or ``gates_path``
    alone with ``gates_only`` (:func:`load_gate_set`).

    ``checks``: names (or a comma-separated string) of the checks to run,
    default all; ``soc0``: see :func:`validate` (a string is parsed as ``--soc0``).
    Bad names or values are a :class:`HevvalInputError` before any file is read.
    """
    from hevval import ingest
    from hevval.validation.checks import select
    from hevval.validation.initial import parse_soc0

    chosen = select(checks)
    soc0 = parse_soc0(soc0) if isinstance(soc0, str) else parse_soc0(None if soc0 is None else float(soc0))
    vehicle = load_vehicle(vehicle_dir or default_vehicle_dir())
    gates = load_gate_set(gates_path, gates_only)
    run = ingest.read(path, mapping=mapping, dbc=dbc, rate=rate)
    return validate(run, vehicle, gates, checks=chosen, soc0=soc0)
