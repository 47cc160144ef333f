"""Drivability of a run: picks the channels from a :class:`~hevval.core.run.Run` and
calls the pure metric :func:`hevval.metrics.drivability.drivability`.

* speed: ``vehicle.speed`` (required);
* a gear shift is in progress where ``amt.state != 0`` (neutral or speed
  testing) or ``amt.gear_cmd != amt.gear``, from whichever of them the run has;
* a clutch engagement is in progress where ``clutch.state == 1`` (slip).
"""

from __future__ import annotations

import numpy as np

from hevval.core.errors import HevvalInputError
from hevval.metrics.drivability import Drivability, drivability
from hevval.core.run import Run

SPEED = "vehicle.speed"


def shift_active(run: Run) -> np.ndarray | None:
    """True where a gear shift is in progress; None when the run has no AMT channels."""
    flags = []
    if "amt.state" in run:
        flags.append(run["amt.state"] != 0)
    if "amt.gear_cmd" in run and "amt.gear" in run:
        flags.append(run["amt.gear_cmd"] != run["amt.gear"])
    return np.logical_or.reduce(flags) if flags else None


def clutch_active(run: Run) -> np.ndarray | None:
    """True where the clutch slips (engaging); None when the run has no ``clutch.state``."""
    return run["clutch.state"] == 1 if "clutch.state" in run else None


def drivability_of_run(run: Run, **opts) -> Drivability:
    """Drivability of ``run``; ``opts`` are those of :func:`~hevval.metrics.drivability.drivability`
    (``rate``, ``cutoff``, ``order``, ``accel_limit``, ``jerk_limit``).

    Raises :class:`HevvalInputError` naming the run's source when it has no
    vehicle speed or the options cannot be used.
    """
    if SPEED not in run:
        raise HevvalInputError(run.meta.source, f"no channel '{SPEED}': drivability needs the vehicle speed")
    try:
        return drivability(run.t, run[SPEED], shift_active=shift_active(run), clutch_active=clutch_active(run),
                           **opts)
    except ValueError as e:
        raise HevvalInputError(run.meta.source, f"drivability: {e}") from None
