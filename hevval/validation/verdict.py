"""The verdict: one function of a result, read by every command and reporter.

Per check a state, and for the run one pass/fail with the reason:

* ``fail`` -- at least one of the check's gates failed (a failure outranks every pass:
  a check with a failing bias gate fails however many of its other gates pass);
* ``skipped`` -- the check could not run (its gates are then failed or, with
  ``on_skipped = "ignore"``, skipped);
* ``pass`` -- it ran, at least one gate was evaluated and none failed;
* ``ungated`` -- it ran but no gate applies to it.

The run passes when something was validated (a check ran and a gate was evaluated) and no
gate failed.  ``hevval validate``, ``campaign validate``, ``campaign report``, the JSON,
the HTML, the JUnit files and the campaign's results table all carry this verdict; none
recomputes it from the metrics.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable

PASS, FAIL, SKIPPED, UNGATED = "pass", "fail", "skipped", "ungated"
#: gate statuses (hevval.metrics.gates): pass, fail, skipped
_GATE_PASS, _GATE_FAIL, _GATE_SKIP = "pass", "fail", "skipped"


def check_state(ran: bool, gate_statuses: Iterable[str]) -> str:
    """A check's state from whether it ran and its gates' statuses (see the module docstring)."""
    statuses = list(gate_statuses)
    if _GATE_FAIL in statuses:
        return FAIL
    if not ran:
        return SKIPPED
    if _GATE_PASS in statuses:
        return PASS
    return UNGATED


@dataclass(frozen=True)
class CheckVerdict:
    name: str
    state: str  # PASS, FAIL, SKIPPED or UNGATED
    failed: tuple[str, ...] = ()  # metrics whose gate failed
    reason: str | None = None  # why the check was skipped

    def as_dict(self) -> dict:
        return {"state": self.state, "failed": list(self.failed), "reason": self.reason}


@dataclass(frozen=True)
class Verdict:
    passed: bool
    nothing_validated: str | None  # why nothing was validated, or None
    checks: dict[str, CheckVerdict] = field(default_factory=dict)
    failed_gates: tuple = ()  # the GateResults that failed
    n_gates: int = 0

    @property
    def summary(self) -> str:
        """One line: ``passed``, ``nothing was validated: ...`` or ``N of M gates failed (check.metric, ...)``."""
        if self.nothing_validated:
            return self.nothing_validated
        if self.passed:
            return f"passed (all {self.n_gates} gates)"
        what = ", ".join(f"{g.check}.{g.metric}" for g in self.failed_gates)
        return f"{len(self.failed_gates)} of {self.n_gates} gates failed ({what})"

    def as_dict(self) -> dict:
        return {"passed": self.passed, "nothing_validated": self.nothing_validated, "summary": self.summary,
                "checks": {k: v.as_dict() for k, v in self.checks.items()}}


def nothing_validated(checks_ran: list[bool], gates) -> str | None:
    """Why nothing was validated, or None: no check ran, or no gate was evaluated.
    Such a result never passes, whatever ``on_skipped`` says."""
    if not any(checks_ran):
        return "nothing was validated: " + ("no check was run" if not checks_ran else "every check was skipped")
    if not any(g.value is not None for g in gates):
        return "nothing was validated: no gate was evaluated" + ("" if gates else " (no gates apply)")
    return None


def judge(result) -> Verdict:
    """The verdict of a :class:`~hevval.validation.result.ValidationResult` (duck-typed: its
    ``checks`` with ``name``/``ran``/``reason`` and its ``gates``)."""
    by_check: dict[str, list] = {}
    for g in result.gates:
        by_check.setdefault(g.check, []).append(g)
    checks = {}
    for c in result.checks:
        gates = by_check.get(c.name, [])
        checks[c.name] = CheckVerdict(c.name, check_state(c.ran, (g.status for g in gates)),
                                      tuple(g.metric for g in gates if g.status == _GATE_FAIL),
                                      None if c.ran else c.reason)
    for name, gates in by_check.items():  # gates of checks that were not selected: reported as their own
        if name not in checks:
            checks[name] = CheckVerdict(name, check_state(False, (g.status for g in gates)),
                                        tuple(g.metric for g in gates if g.status == _GATE_FAIL))
    nothing = nothing_validated([c.ran for c in result.checks], result.gates)
    failed = tuple(g for g in result.gates if g.status == _GATE_FAIL)
    return Verdict(passed=nothing is None and not failed, nothing_validated=nothing, checks=checks,
                   failed_gates=failed, n_gates=len(result.gates))
