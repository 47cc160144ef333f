"""The validation orchestrator: run the checks of Table 2 on a run, score them,
apply the gates.  ``validate_file`` is what ``hevval validate`` calls."""

from __future__ import annotations

import datetime as _dt
import os
from pathlib import Path
from typing import Iterable

import numpy as np

from hevval import __version__
from hevval.core.channels import unit_of
from hevval.validation.checks import CHECKS, Check, Inputs
from hevval.core import resources
from hevval.metrics import gates as _gates
from hevval.metrics.fit import fit_metrics
from hevval.models.params import Vehicle, default_vehicle_dir, load_vehicle
from hevval.validation.result import OK, SKIPPED, CheckResult, ValidationResult
from hevval.core.run import DEFAULT_RATE, Run

DEFAULT_GATES = resources.default_gates()


def run_check(check: Check, run: Run, vehicle: Vehicle, given: dict[str, float] | None = None,
              soc0: float | str | None = None) -> CheckResult:
    """One check: its model driven by the measured inputs (and the initial values
    in ``given``, by channel), scored against the measured output.  Skipped, with
    the reason, when the vehicle lacks a section the check needs or the run a channel.
    ``soc0`` is what ``--soc0`` asked for (None: nothing): the reason never names an
    initial SOC as missing when it was given, and suggests ``--soc0`` when it was not."""
    base = dict(check=check, unit=unit_of(check.output) or "")
    absent = vehicle.missing(check.needs)
    if absent:
        return CheckResult(**base, status=SKIPPED, reason="vehicle has no " + ", ".join(f"[{s}]" for s in absent))
    missing = run.missing(check.channels_needed(given))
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
    x = Inputs(run, check.inputs, check.initial, {k: v for k, v in (given or {}).items() if k in check.initial})
    sim = np.asarray(check.model(x, vehicle), dtype=float)
    exp = np.asarray(run[check.output], dtype=float)
    return CheckResult(**base, status=OK, experiment=exp, simulation=sim,
                       metrics=fit_metrics(exp, sim, dt=1.0 / run.rate))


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
            verdicts += _gates.evaluate(gates, r.name, r.metrics, r.reason)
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


def validate_file(path: str | os.PathLike, mapping=None, dbc=None, vehicle_dir=None, gates_path=None,
                  rate: float = DEFAULT_RATE, checks: str | Iterable[str] | None = None,
                  soc0: float | str | None = None) -> ValidationResult:
    """Read ``path`` (any supported format), validate it, apply ``gates_path``
    (default: the shipped ``datasets/gates/default.toml``).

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
    gates = _gates.load_gates(gates_path or DEFAULT_GATES, {c.name for c in CHECKS})
    run = ingest.read(path, mapping=mapping, dbc=dbc, rate=rate)
    return validate(run, vehicle, gates, checks=chosen, soc0=soc0)
