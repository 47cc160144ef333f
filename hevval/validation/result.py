"""What a validation found: the one object every reporter reads.

A :class:`ValidationResult` holds, per check, the aligned measured and
simulated series and their metrics, the gate verdicts, the provenance (input
file and its SHA-256, vehicle, hevval version) and the run itself, so that a
report can draw context channels (speed, gear, clutch state) without reading
any file again.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from hevval.validation.checks import Check
from hevval.metrics.fit import FitMetrics
from hevval.metrics.gates import GateResult
from hevval.core.run import Run

OK, SKIPPED = "ok", "skipped"


@dataclass(frozen=True)
class Sampling:
    """How a check's output was logged and scored."""

    grid_hz: float  # the check's grid
    output_hz: float  # median logged rate of the measured output
    output_samples: int  # logged samples of the output in the check's window
    grid_samples: int  # grid samples in the window
    at_measured_instants: bool  # scored at the logged instants (output sparser than the grid)
    inputs_hz: dict = field(default_factory=dict)  # median logged rate of each input

    @property
    def upsampling(self) -> float:
        """Grid samples per logged output sample in the window (1 for a log at the grid's rate)."""
        return self.grid_samples / self.output_samples if self.output_samples else float("nan")

    def as_dict(self) -> dict:
        return {"grid_hz": self.grid_hz, "output_hz": self.output_hz, "output_samples": self.output_samples,
                "grid_samples": self.grid_samples, "upsampling": self.upsampling,
                "scored_at": "measured instants" if self.at_measured_instants else "grid",
                "inputs_hz": dict(self.inputs_hz)}


@dataclass(frozen=True)
class CheckResult:
    check: Check  # what was checked (Table 2 entry)
    unit: str  # SI unit of the compared channel
    status: str  # OK or SKIPPED
    reason: str | None = None
    experiment: np.ndarray | None = None  # on the check's grid ``t``
    simulation: np.ndarray | None = None
    metrics: FitMetrics | None = None
    #: the check's own grid [s] on the run's time axis (its window: the span of its own channels)
    t: np.ndarray | None = None
    sampling: Sampling | None = None
    #: samples not scored, by why: "not defined: <declaration>", "input not measured", "output not measured"
    excluded: dict = field(default_factory=dict)
    #: where the model gave no value although it is declared defined: (t0, t1, samples) on the run's time axis
    model_failures: tuple = ()
    totals: tuple = ()  # hevval.metrics.totals.Total
    #: (t, experiment, simulation) at the logged instants of the output when scored there (the
    #: experiment NaN at the instants not scored)
    points: tuple | None = None
    #: the grid samples scored (True) or left out: not defined, input or output not logged
    scored: np.ndarray | None = None
    notes: tuple = ()  # what else a reader should know (restarts after a gap, lag from the interpolated output)

    # the check's description, read through (reporters use these names)
    name = property(lambda self: self.check.name)
    title = property(lambda self: self.check.title)
    inputs = property(lambda self: self.check.inputs)
    initial = property(lambda self: self.check.initial)
    output = property(lambda self: self.check.output)
    equations = property(lambda self: self.check.equations)
    verifies = property(lambda self: self.check.verifies)

    @property
    def ran(self) -> bool:
        """The check ran (it was not skipped)."""
        return self.status == OK

    @property
    def residual(self) -> np.ndarray | None:
        return None if self.experiment is None else self.simulation - self.experiment

    @property
    def values(self) -> dict:
        """Every gated quantity by name: the fit metrics and the totals' errors [%]."""
        if self.metrics is None:
            return {}
        out = {k: v for k, v in self.metrics.as_dict().items() if k != "reason"}
        out.update({tot.name: tot.error_percent for tot in self.totals})
        return out

    @property
    def model_failure_count(self) -> int:
        return int(sum(n for _, _, n in self.model_failures))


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

    @functools.cached_property
    def verdict(self):
        """The verdict (:func:`hevval.validation.verdict.judge`): what every reporter and command reads."""
        from hevval.validation.verdict import judge

        return judge(self)

    @property
    def nothing_validated(self) -> str | None:
        """Why nothing was validated, or None: every check was skipped, or no gate
        was evaluated.  Such a result never passes, whatever ``on_skipped`` says."""
        return self.verdict.nothing_validated

    @property
    def passed(self) -> bool:
        """True when at least one gate was evaluated and no gate failed."""
        return self.verdict.passed

    @property
    def failed_gates(self) -> list[GateResult]:
        return list(self.verdict.failed_gates)

    def check(self, name: str) -> CheckResult:
        return next(c for c in self.checks if c.name == name)
