"""Motor component (paper eqs. (4)-(5)): the torque the PM motor gives for the HCU's target.

The envelope (4) and the electric power (6)-(7) are the twins in :mod:`hevval.sim.plant`
(``motor_limits``, ``motor_power``).  Torque [N m] at the gearbox input shaft, positive
driving; the current loop is the first-order lag (5).
"""

from __future__ import annotations

from hevval.sim._jit import component
from hevval.sim._records import MotorState
from hevval.sim.plant import lag


@component
def step(ms, t_cmd, lo, hi, a_m):
    """The state after one step, :class:`~hevval.sim._records.MotorState`, whose ``t_m`` is the
    torque [N m] after the step, from the state ``ms`` and the HCU's command ``t_cmd`` [N m]
    (already within the battery's limits, :func:`hevval.sim.hcu.controller.step`): the current
    loop's lag (5) with ``a_m`` = exp(-dt / tau_m), within the envelope (4) ``lo``..``hi`` [N m]
    at this step's speed."""
    return MotorState(min(max(lag(ms.t_m, t_cmd, a_m), lo), hi))
