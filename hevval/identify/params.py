"""What an identifier hands back: named numbers with unit, 95 % interval and source runs."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field


@dataclass(frozen=True)
class Estimate:
    """One identified number, in the unit it is written with (``unit``)."""

    name: str  # e.g. "tau1", "ocv@0.55", "r0_discharge@0.50"
    value: float
    unit: str
    lo: float  # 95 % interval
    hi: float
    measured: bool = True  # False: outside what the runs cover (set by the smoothness penalty or extrapolated)
    note: str = ""
    at: float | None = None  # the table axis value of a knot (e.g. its SOC), None for a scalar

    @property
    def wide(self) -> bool:
        """The interval is wider than the parameter itself (|hi - lo| > |value|): not identified."""
        return bool(self.measured) and bool(not math.isfinite(self.hi - self.lo) or (self.hi - self.lo) > abs(self.value))

    def as_dict(self) -> dict:
        d = {k: v for k, v in asdict(self).items() if v is not None}
        return {**d, "measured": bool(self.measured), "wide": bool(self.wide)}


@dataclass
class Identified:
    """The result of one identifier: the section(s) to write and their provenance."""

    kind: str  # "battery", "roadload", "fuel_meter"
    runs: list[str]
    estimates: list[Estimate]
    notes: list[str] = field(default_factory=list)
    train_metrics: dict = field(default_factory=dict)  # run name -> FitMetrics
    extra: dict = field(default_factory=dict)

    def flagged(self) -> list[Estimate]:
        return [e for e in self.estimates if e.wide]

    def get(self, name: str) -> Estimate:
        for e in self.estimates:
            if e.name == name:
                return e
        raise KeyError(name)
