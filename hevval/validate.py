"""The validation orchestrator: run every check of Table 2 on a run, score it,
apply the gates.  ``validate_file`` is what ``hevval validate`` calls."""

from __future__ import annotations

import datetime as _dt
import os
from pathlib import Path

import numpy as np

from hevval import __version__
from hevval.channels import unit_of
from hevval.checks import CHECKS, Check, Inputs
from hevval import resources
from hevval.metrics import gates as _gates
from hevval.metrics.fit import fit_metrics
from hevval.models.params import Vehicle, default_vehicle_dir, load_vehicle
from hevval.result import OK, SKIPPED, CheckResult, ValidationResult
from hevval.run import DEFAULT_RATE, Run

DEFAULT_GATES = resources.default_gates()


def run_check(check: Check, run: Run, vehicle: Vehicle) -> CheckResult:
    """One check: its model driven by the measured inputs, scored against the measured output."""
    base = dict(check=check, unit=unit_of(check.output) or "")
    missing = run.missing(check.required)
    if missing:
        return CheckResult(**base, status=SKIPPED, reason="missing channel(s): " + ", ".join(missing))
    sim = np.asarray(check.model(Inputs(run, check.inputs, check.initial), vehicle), dtype=float)
    exp = np.asarray(run[check.output], dtype=float)
    return CheckResult(**base, status=OK, experiment=exp, simulation=sim,
                       metrics=fit_metrics(exp, sim, dt=1.0 / run.rate))


def validate(run: Run, vehicle: Vehicle, gates: _gates.GateSet | None = None,
             checks: tuple[Check, ...] = CHECKS) -> ValidationResult:
    """Validate ``run`` against the subsystem models of ``vehicle``; gates optional."""
    results = [run_check(c, run, vehicle) for c in checks]
    verdicts = []
    if gates is not None:
        for r in results:
            verdicts += _gates.evaluate(gates, r.name, r.metrics, r.reason)
    extras = {}
    if "vehicle.speed" in run and len(run) >= 3:  # the drivability figures (Fig. 17)
        from hevval.drivability import drivability_of_run

        extras["drivability"] = drivability_of_run(run)
    return ValidationResult(
        source=run.meta.source, sha256=run.meta.sha256, start_time=run.meta.start_time,
        hevval_version=__version__, vehicle_name=vehicle.name, vehicle_path=vehicle.path,
        rate=run.rate, created=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        t=run.t, checks=results, gates=verdicts, gates_source=None if gates is None else gates.source, run=run,
        extras=extras)


def validate_file(path: str | os.PathLike, mapping=None, dbc=None, vehicle_dir=None, gates_path=None,
                  rate: float = DEFAULT_RATE) -> ValidationResult:
    """Read ``path`` (any supported format), validate it, apply ``gates_path``
    (default: the shipped ``datasets/gates/default.toml``)."""
    from hevval import ingest

    vehicle = load_vehicle(vehicle_dir or default_vehicle_dir())
    gates = _gates.load_gates(gates_path or DEFAULT_GATES, {c.name for c in CHECKS})
    run = ingest.read(path, mapping=mapping, dbc=dbc, rate=rate)
    return validate(run, vehicle, gates)
