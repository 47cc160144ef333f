"""Diesel engine: throttle map (2) and fuel map (3); the idle and speed PI
control of eq. (1) lives with the simulator (:mod:`hevval.sim`).

Units: speed [rad/s], torque [N m] at the crankshaft, fuel rate [kg/s],
throttle 0..1 of the full-load torque.
"""

from __future__ import annotations

import numpy as np

from hevval.models.params import EngineParams


def torque(throttle, speed, p: EngineParams) -> np.ndarray:
    """Engine torque from throttle and speed, eq. (2).

    T_e = T_mot(w) + alpha * (T_max(w) - T_mot(w)): at zero throttle the engine
    delivers its (negative) motoring torque, at full throttle the full-load
    torque.  ``throttle`` is clipped to 0..1.
    """
    a = np.clip(np.asarray(throttle, dtype=float), 0.0, 1.0)
    t_max, t_mot = p.full_load(speed), p.motoring(speed)
    return t_mot + a * (t_max - t_mot)


def throttle_for_torque(torque_demand, speed, p: EngineParams) -> np.ndarray:
    """Inverse of :func:`torque`: the throttle that gives ``torque_demand`` [N m] at ``speed``."""
    t_max, t_mot = p.full_load(speed), p.motoring(speed)
    span = np.maximum(t_max - t_mot, 1e-9)
    return np.clip((np.asarray(torque_demand, dtype=float) - t_mot) / span, 0.0, 1.0)


def fuel_rate(torque_out, speed, p: EngineParams) -> np.ndarray:
    """Fuel mass flow [kg/s] from the fuel map at (speed, torque), eq. (3).

    The map holds zero for negative torque (fuel cut-off while motoring);
    outside its axes the edge value is used.
    """
    return np.maximum(p.fuel_map(speed, torque_out), 0.0)


def fuel_power(fuel_rate_kg_s, p: EngineParams) -> np.ndarray:
    """Chemical power of the fuel flow [W] (lower heating value)."""
    return np.asarray(fuel_rate_kg_s, dtype=float) * p.fuel_lhv

