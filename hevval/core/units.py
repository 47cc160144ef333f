"""The one unit table: conversion of source units to the SI units of the
canonical channels.  Used by the ingest mapping (and by the report at the
other edge, to show km/h and rpm).

``to_si(values, unit, target)`` converts ``values`` given in ``unit`` into the
SI unit ``target`` and refuses conversions across dimensions (km/h onto an
engine speed).  Volume flows convert to mass flows through a fuel density.

Unit strings as real files spell them (``kmh``, ``kph``, ``1/min``, ``U/min``,
``degC``, ``°C``, ``Nm``, ``l/h``, ``m/s2`` ...) are mapped onto the table's
keys by :func:`normalize`, including ``°`` mis-decoded from a UTF-8 DBC read
as cp1252 (``Â°C``).  Celsius converts to kelvin with its offset.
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
    # temperature (degC carries an offset, see OFFSETS)
    "K": ("K", 1.0),
    "degC": ("K", 1.0),
    # pressure
    "Pa": ("Pa", 1.0),
    "kPa": ("Pa", 1e3),
    "bar": ("Pa", 1e5),
    "mbar": ("Pa", 1e2),
    "hPa": ("Pa", 1e2),
    "MPa": ("Pa", 1e6),
    "psi": ("Pa", 6894.757293168361),  # lbf/in^2: 4.4482216152605 N / (0.0254 m)^2, exact by definition
    # ratio
    "1": ("1", 1.0),
    "-": ("1", 1.0),
    "%": ("1", 0.01),
    # torque
    "N m": ("N m", 1.0),
    "Nm": ("N m", 1.0),
    "N.m": ("N m", 1.0),
    "kN m": ("N m", 1e3),
    "cN m": ("N m", 1e-2),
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
    "kV": ("V", 1e3),
    "Ah": ("C", 3600.0),
    # time, distance, acceleration
    "s": ("s", 1.0),
    "ms": ("s", 1e-3),
    "us": ("s", 1e-6),
    "ns": ("s", 1e-9),
    "m": ("m", 1.0),
    "km": ("m", 1e3),
    "cm": ("m", 1e-2),
    "mm": ("m", 1e-3),
    "m/s^2": ("m/s^2", 1.0),
    "h": ("s", 3600.0),
    "min": ("s", 60.0),
    "kWh": ("J", 3.6e6),
    "Wh": ("J", 3600.0),
    "J": ("J", 1.0),
}

#: SI value = factor * value + offset, for units with an offset
OFFSETS: dict[str, float] = {"degC": 273.15}

#: spellings found in vendor DBCs, MF4 and CSV headers -> key of UNITS
#: (matched after stripping, removing blanks around "/" and, failing that, ignoring case)
ALIASES: dict[str, str] = {
    "rpm": "rpm", "RPM": "rpm", "U/min": "rpm", "r/min": "rpm", "rev/min": "rpm", "min-1": "rpm",
    "min^-1": "rpm", "1/min": "1/min", "rad/sec": "rad/s",
    "kmh": "km/h", "km/hr": "km/h", "kph": "kph", "Km/h": "km/h", "KPH": "km/h", "m/sec": "m/s",
    "degC": "degC", "deg C": "degC", "°C": "degC", "\u00c2\u00b0C": "degC", "\u00baC": "degC", "C°": "degC",
    "Celsius": "degC", "degrees C": "degC", "K": "K",
    "°": "deg", "\u00c2\u00b0": "deg", "degree": "deg", "degrees": "deg",
    "percent": "%", "%": "%", "pct": "%",
    "Nm": "Nm", "N*m": "N m", "N-m": "N m",
    "l/h": "l/h", "L/h": "L/h", "ltr/h": "L/h", "lph": "L/h", "L/hr": "L/h", "l/hr": "L/h",
    "m/s2": "m/s^2", "m/s²": "m/s^2", "m/s\u00c2\u00b2": "m/s^2", "m/s/s": "m/s^2",
    "Volt": "V", "volt": "V", "Amp": "A", "amp": "A",
    "sec": "s", "msec": "ms",
    # spelled out, as opendbc's and Vector's J1939 DBCs write them
    "meter": "m", "meters": "m", "Meters": "m", "Minutes": "min", "millimeter": "mm", "centimeter": "cm", "kilometer": "km",
    "deg/sec": "deg/s", "degrees/s": "deg/s", "degK": "K", "watts": "W", "watt": "W",
    "amps": "A", "ampere": "A", "volts": "V", "millisecond": "ms", "second": "s", "seconds": "s",
    "minute": "min", "minutes": "min", "hour": "h", "hours": "h", "unitless": "1",
    # CANdb++ unit names (Vector's unit database, seen in VW DBCs): Unit_<word stems>
    "Unit_None": "1", "Unit_PerCent": "%", "Unit_Percent": "%", "Unit_NewtoMeter": "N m",
    "Unit_centiNewtoMeter": "cN m", "Unit_MeterPerSeconSquar": "m/s^2", "Unit_MeterPerSquareSecond": "m/s^2",
    "Unit_Meter": "m", "Unit_MilliMeter": "mm", "Unit_Centimeter": "cm", "Unit_KiloMeter": "km",
    "Unit_KiloMeterPerHour": "km/h", "Unit_KilometerPerHour": "km/h", "Unit_MeterPerSecon": "m/s",
    "Unit_MeterPerSecond": "m/s", "Unit_DegreCelsi": "degC", "Unit_MinutInver": "rpm", "Unit_Secon": "s",
    "Unit_MilliSecon": "ms", "Unit_Minut": "min", "Unit_Hours": "h", "Unit_DegreOfArc": "deg",
    "Unit_DegreeOfArc": "deg", "Unit_DegreOfArcPerSecon": "deg/s", "Unit_DegreePerSecond": "deg/s",
    "Unit_rad": "rad", "Unit_Amper": "A", "Unit_MilliAmper": "mA", "Unit_AmperHour": "Ah", "Unit_Volt": "V",
    "Unit_MilliVolt": "mV", "Unit_Watt": "W", "Unit_KiloWatt": "kW", "Unit_WattHour": "Wh",
    "Unit_Bar": "bar", "Unit_MilliBar": "mbar", "Unit_KiloPascal": "kPa", "Unit_Pascal": "Pa",
    "lbf/in^2": "psi", "lbf/in2": "psi", "lb/in2": "psi", "lb/in^2": "psi", "Bar": "bar", "mBar": "mbar",
}


def normalize(unit: str | None) -> str | None:
    """The key of :data:`UNITS` for a unit string as a file spells it, or None for
    no unit (empty); raises :class:`UnitError` for a spelling it does not know."""
    if unit is None:
        return None
    u = " ".join(str(unit).split())
    if not u:
        return None
    u = u.replace(" /", "/").replace("/ ", "/")
    if u in UNITS:
        return u
    if u in ALIASES:
        return ALIASES[u]
    low = u.lower()
    for table in (UNITS, ALIASES):
        for k, v in table.items():
            # KM/H, KW, Rpm, but never M (mega) for m (milli)
            if k.lower() == low and not (u[0] == "M" and k[0] == "m"):
                return k if table is UNITS else v
    raise UnitError(f"unknown unit '{unit}' (known: {', '.join(sorted(UNITS))} and spellings of them)")


class UnitError(ValueError):
    """A unit is unknown or does not fit the target channel's dimension."""


def si_unit(unit: str) -> str:
    """The SI unit (dimension) of ``unit``, e.g. ``rad/s`` for ``rpm``."""
    key = normalize(unit)
    if key is None:
        raise UnitError("empty unit")
    return UNITS[key][0]


def factor(unit: str, target: str, density: float = DIESEL_DENSITY) -> float:
    """Multiplier from ``unit`` to the SI unit ``target``.

    ``density`` [kg/m^3] is used only to turn a volume flow into a mass flow.
    """
    src_si = si_unit(unit)
    f = UNITS[normalize(unit)][1]
    if src_si == target:
        return f
    if src_si == "m^3/s" and target == "kg/s":
        return f * density
    raise UnitError(f"unit '{unit}' ({src_si}) cannot be converted to {target}")


def to_si(values, unit: str, target: str | None = None, density: float = DIESEL_DENSITY) -> np.ndarray:
    """``values`` in ``unit`` -> SI ``target`` (default: the unit's own SI unit), offsets included."""
    key = normalize(unit)
    f = factor(unit, target, density) if target else UNITS[key][1]
    return np.asarray(values, dtype=float) * f + OFFSETS.get(key, 0.0)


def from_si(values, unit: str) -> np.ndarray:
    """Inverse conversion, for reports (``unit`` must not be a volume flow)."""
    key = normalize(unit)
    return (np.asarray(values, dtype=float) - OFFSETS.get(key, 0.0)) / UNITS[key][1]
