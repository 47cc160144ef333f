"""Dry clutch: first-order actuator (12), transmissible torque (13), and the
open/slip/lock torque of the state machine (14)-(15).

Position is actuator travel [rad]: 0 is fully open, ``position_max`` fully
closed.  Torques [N m] are positive when the engine drives the input shaft.
"""

from __future__ import annotations

import numpy as np

from hevval.models.params import ClutchParams

OPEN, SLIP, LOCK = 0, 1, 2


def actuator_response(position_cmd, dt: float, p: ClutchParams, initial: float = 0.0) -> np.ndarray:
    """Actuator position from its command, tau dx/dt + x = x_cmd, eq. (12)."""
    from hevval.models.dynamics import first_order_lag

    return first_order_lag(position_cmd, dt, p.actuator_time_constant, initial)


def torque_capacity(position, p: ClutchParams) -> np.ndarray:
    """Kinetic (slipping) torque capacity T_c,max(x) [N m] at actuator position x, eq. (13)."""
    return p.torque_curve(position)


def transmitted_torque(demand, position, p: ClutchParams) -> tuple[np.ndarray, np.ndarray]:
    """Torque through the clutch and its state, for a torque ``demand`` [N m] from the engine side.

    The clutch sticks while the demand stays within its static capacity
    gamma * T_c,max(x) (gamma > 1, the static friction factor) and transmits the
    demand; otherwise it slips and transmits the kinetic capacity T_c,max(x)
    with the sign of the demand (eqs. (13)-(15)).  With zero capacity it is open.
    Returns (torque, state) with state 0 open, 1 slip, 2 lock.
    """
    d = np.asarray(demand, dtype=float)
    cap = torque_capacity(position, p)
    lock = np.abs(d) <= p.static_friction_factor * cap
    torque = np.where(lock, d, np.sign(d) * cap)
    state = np.where(cap <= 0, OPEN, np.where(lock, LOCK, SLIP))
    return np.where(cap <= 0, 0.0, torque), state
