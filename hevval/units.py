"""The one unit table: conversion of source units to the SI units of the
canonical channels.  Used by the ingest mapping (and by the report at the
other edge, to show km/h and rpm).

``to_si(values, unit, target)`` converts ``values`` given in ``unit`` into the
SI unit ``target`` and refuses conversions across dimensions (km/h onto an
engine speed).  Volume flows convert to mass flows through a fuel density.
"""

from __future__ import annotations

import math

import numpy as np

#: density of diesel fuel used for volume <-> mass conversion [kg/m^3];
#: EN 590 allows 820..845 kg/m^3 at 15 degC, 835 is the usual reference value.
DIESEL_DENSITY = 835.0

# unit -> (SI unit, factor); SI value = factor * value
UNITS: dict[str, tuple[str, float]] = {
    # angular speed
    "rad/s": ("rad/s", 1.0),
    "rpm": ("rad/s", 2.0 * math.pi / 60.0),
    "1/min": ("rad/s", 2.0 * math.pi / 60.0),
    "deg/s": ("rad/s", math.pi / 180.0),
    # speed
    "m/s": ("m/s", 1.0),
    "km/h": ("m/s", 1.0 / 3.6),
    "kph": ("m/s", 1.0 / 3.6),
    "mph": ("m/s", 0.44704),
    # angle / actuator travel
    "rad": ("rad", 1.0),
    "deg": ("rad", math.pi / 180.0),
    # ratio
    "1": ("1", 1.0),
    "-": ("1", 1.0),
    "%": ("1", 0.01),
    # torque
    "N m": ("N m", 1.0),
    "Nm": ("N m", 1.0),
    "N.m": ("N m", 1.0),
    "kN m": ("N m", 1e3),
    # mass flow
    "kg/s": ("kg/s", 1.0),
    "g/s": ("kg/s", 1e-3),
    "g/h": ("kg/s", 1e-3 / 3600.0),
    "kg/h": ("kg/s", 1.0 / 3600.0),
    # volume flow (fuel meters)
    "L/h": ("m^3/s", 1e-3 / 3600.0),
    "l/h": ("m^3/s", 1e-3 / 3600.0),
    "mL/s": ("m^3/s", 1e-6),
    "m^3/s": ("m^3/s", 1.0),
    # power
    "W": ("W", 1.0),
    "kW": ("W", 1e3),
    # electrical
    "A": ("A", 1.0),
    "mA": ("A", 1e-3),
    "V": ("V", 1.0),
    "mV": ("V", 1e-3),
    "Ah": ("C", 3600.0),
    # time, distance, acceleration
    "s": ("s", 1.0),
    "ms": ("s", 1e-3),
    "us": ("s", 1e-6),
    "ns": ("s", 1e-9),
    "m": ("m", 1.0),
    "km": ("m", 1e3),
    "m/s^2": ("m/s^2", 1.0),
}


class UnitError(ValueError):
    """A unit is unknown or does not fit the target channel's dimension."""


def si_unit(unit: str) -> str:
    try:
        return UNITS[unit][0]
    except KeyError:
        raise UnitError(f"unknown unit '{unit}' (known: {', '.join(sorted(UNITS))})") from None


def factor(unit: str, target: str, density: float = DIESEL_DENSITY) -> float:
    """Multiplier from ``unit`` to the SI unit ``target``.

    ``density`` [kg/m^3] is used only to turn a volume flow into a mass flow.
    """
    src_si = si_unit(unit)
    f = UNITS[unit][1]
    if src_si == target:
        return f
    if src_si == "m^3/s" and target == "kg/s":
        return f * density
    raise UnitError(f"unit '{unit}' ({src_si}) cannot be converted to {target}")


def to_si(values, unit: str, target: str, density: float = DIESEL_DENSITY) -> np.ndarray:
    return np.asarray(values, dtype=float) * factor(unit, target, density)


def from_si(values, unit: str) -> np.ndarray:
    """Inverse conversion, for reports (``unit`` must not be a volume flow)."""
    return np.asarray(values, dtype=float) / UNITS[unit][1]
