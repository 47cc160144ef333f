"""What a validation found: the one object every reporter reads.

A :class:`ValidationResult` holds, per check, the aligned measured and
simulated series and their metrics, the gate verdicts, the provenance (input
file and its SHA-256, vehicle, hevval version) and the run itself, so that a
report can draw context channels (speed, gear, clutch state) without reading
any file again.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hevval.validation.checks import Check
from hevval.metrics.fit import FitMetrics
from hevval.metrics.gates import FAIL, GateResult
from hevval.core.run import Run

OK, SKIPPED = "ok", "skipped"


@dataclass(frozen=True)
class CheckResult:
    check: Check  # what was checked (Table 2 entry)
    unit: str  # SI unit of the compared channel
    status: str  # OK or SKIPPED
    reason: str | None = None
    experiment: np.ndarray | None = None
    simulation: np.ndarray | None = None
    metrics: FitMetrics | None = None

    # the check's description, read through (reporters use these names)
    name = property(lambda self: self.check.name)
    title = property(lambda self: self.check.title)
    inputs = property(lambda self: self.check.inputs)
    initial = property(lambda self: self.check.initial)
    output = property(lambda self: self.check.output)
    equations = property(lambda self: self.check.equations)
    verifies = property(lambda self: self.check.verifies)

    @property
    def residual(self) -> np.ndarray | None:
        return None if self.experiment is None else self.simulation - self.experiment


@dataclass(frozen=True)
class ValidationResult:
    source: str | None
    sha256: str | None
    start_time: float | None
    hevval_version: str
    vehicle_name: str
    vehicle_path: str | None
    rate: float
    created: str  # ISO 8601, UTC
    t: np.ndarray
    checks: list[CheckResult]
    gates: list[GateResult]
    gates_source: str | None
    run: Run
    extras: dict = field(default_factory=dict)  # further figures (drivability, ...) by name
    initial: tuple = ()  # hevval.validation.initial.InitialValue: values at t = 0 given, not measured (--soc0)

    @property
    def evaluated_gates(self) -> list[GateResult]:
        """Gates whose metric was computed (not those of skipped checks)."""
        return [g for g in self.gates if g.value is not None]

    @property
    def nothing_validated(self) -> str | None:
        """Why nothing was validated, or None: every check was skipped, or no gate
        was evaluated.  Such a result never passes, whatever ``on_skipped`` says."""
        if not any(c.status == OK for c in self.checks):
            return "nothing was validated: " + ("no check was run" if not self.checks else "every check was skipped")
        if not self.evaluated_gates:
            return "nothing was validated: no gate was evaluated" + ("" if self.gates else " (no gates apply)")
        return None

    @property
    def passed(self) -> bool:
        """True when at least one gate was evaluated and no gate failed."""
        return self.nothing_validated is None and not any(g.status == FAIL for g in self.gates)

    @property
    def failed_gates(self) -> list[GateResult]:
        return [g for g in self.gates if g.status == FAIL]

    def check(self, name: str) -> CheckResult:
        return next(c for c in self.checks if c.name == name)
