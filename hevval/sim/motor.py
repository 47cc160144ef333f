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
def step(ms, t_target, lo_batt, hi_batt, lo, hi, a_m):
    """(command [N m], the state after, :class:`~hevval.sim._records.MotorState`, whose ``t_m`` is the
    torque [N m] after the step) from the state ``ms``: the HCU's ``t_target`` within the battery's limits
    ``lo_batt``..``hi_batt`` (the HCU never commands beyond the pack's SOC/voltage limits), then
    the current loop's lag (5) with ``a_m`` = exp(-dt / tau_m), within the envelope (4)
    ``lo``..``hi`` at this step's speed."""
    cmd = min(max(t_target, lo_batt), hi_batt)
    t_m = lag(ms.t_m, cmd, a_m)
    return cmd, MotorState(min(max(t_m, lo), hi))
