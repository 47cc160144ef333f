"""Permanent-magnet traction motor with inverter: torque envelope (4), torque
response (5), efficiency (6) and electric power (7).

Units: speed [rad/s] of the motor shaft (= gearbox input shaft), torque [N m],
positive when driving, negative when regenerating; electric power [W],
positive when drawn from the battery bus.
"""

from __future__ import annotations

import numpy as np

from hevval.models.params import MotorParams


def torque_limits(speed, p: MotorParams) -> tuple[np.ndarray, np.ndarray]:
    """(min, max) torque [N m] at ``speed``, eq. (4); min <= 0 is the regeneration limit."""
    w = np.abs(np.asarray(speed, dtype=float))
    return p.min_torque(w), p.max_torque(w)


def limit_torque(torque_cmd, speed, p: MotorParams) -> np.ndarray:
    """Commanded torque clipped to the speed-dependent envelope, eq. (4)."""
    lo, hi = torque_limits(speed, p)
    return np.clip(np.asarray(torque_cmd, dtype=float), lo, hi)


def torque_response(torque_cmd, dt: float, p: MotorParams, initial: float = 0.0) -> np.ndarray:
    """First-order torque response tau dT/dt = T_cmd - T, eq. (5), for commands sampled at ``dt`` [s]."""
    from hevval.models.dynamics import first_order_lag

    return first_order_lag(torque_cmd, dt, p.time_constant, initial)


def electric_power(torque, speed, p: MotorParams) -> np.ndarray:
    """Electric power [W] at the inverter terminals, eqs. (6)-(7).

    P_el = T w + P_loss(T, w), from the map of electric power over speed and
    torque; positive when motoring, negative when generating.
    """
    return p.power_map(np.abs(np.asarray(speed, dtype=float)), torque)


def efficiency(torque, speed, p: MotorParams) -> np.ndarray:
    """Efficiency of motor plus inverter [-], eq. (6): P_mech/P_el motoring, P_el/P_mech generating.

    NaN where the mechanical power is zero (efficiency undefined).
    """
    t = np.asarray(torque, dtype=float)
    w = np.abs(np.asarray(speed, dtype=float))
    p_mech = t * w
    p_el = electric_power(t, w, p)
    with np.errstate(divide="ignore", invalid="ignore"):
        eta = np.where(p_mech > 0, p_mech / p_el, p_el / p_mech)
    return np.where(np.abs(p_mech) > 1e-9, eta, np.nan)
