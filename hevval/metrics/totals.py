"""Cycle totals of a check: the integrated quantity, measured against simulated (the paper's Table 5).

The paper judges fuel by the cycle total, not sample by sample (Section 4.1: the fuel
meter is too slow for the rate; Table 5: 27.6 against 27.95 L/100 km, -1.3 %), and the
battery by the energy it stores and gives back.  A check that has such a quantity reports
it as a :class:`Total`: the integral over the samples it scored of the measured and of the
simulated series, and the relative error (simulated - measured) / measured in %.  A gate
on a total (``total_fuel = [-1.95, 1.95]``) bounds that error in %.

Integrals are trapezoidal over the intervals whose both ends were scored, the same
intervals for the measured and the simulated series, so a sample left out (a gap, a
state the model does not describe) leaves out the same time from both.

==========================  ==================================================  =====
total                       definition                                          unit
==========================  ==================================================  =====
``total_fuel``              ∫ ṁ_f dt                                            kg
``total_fuel_per_100km``    100 ∫ ṁ_f dt / ρ_fuel / ∫ V dt (V measured)         L/100 km
``total_energy_stored``     ∫ (V_b I_b)⁺ dt, V_b measured                        kJ
``total_energy_drawn``      ∫ (−V_b I_b)⁺ dt, V_b measured                       kJ
``total_charge_in``         ∫ I_b⁺ dt                                           Ah
``total_charge_out``        ∫ (−I_b)⁺ dt                                        Ah
``total_distance``          ∫ V dt                                              km
==========================  ==================================================  =====

``battery.current`` is positive when charging (eq. (11)), so V_b I_b > 0 is stored energy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: every total a check may report: name -> (what it is, unit)
TOTALS = {
    "total_fuel": ("fuel used", "kg"),
    "total_fuel_per_100km": ("fuel consumption", "L/100 km"),
    "total_energy_stored": ("energy stored in the battery", "kJ"),
    "total_energy_drawn": ("energy drawn from the battery", "kJ"),
    "total_charge_in": ("charge into the battery", "Ah"),
    "total_charge_out": ("charge out of the battery", "Ah"),
    "total_distance": ("distance", "km"),
}


@dataclass(frozen=True)
class Total:
    """One cycle total: measured and simulated value (unit of :data:`TOTALS`), and its error."""

    name: str
    measured: float
    simulated: float

    @property
    def quantity(self) -> str:
        return TOTALS[self.name][0]

    @property
    def unit(self) -> str:
        return TOTALS[self.name][1]

    @property
    def error_percent(self) -> float:
        """100 (simulated − measured) / measured; NaN when the measured total is zero or not finite."""
        return relative_error(self.simulated, self.measured)

    def as_dict(self) -> dict:
        return {"name": self.name, "quantity": self.quantity, "unit": self.unit, "measured": self.measured,
                "simulated": self.simulated, "error_percent": self.error_percent}


def relative_error(value: float, reference: float) -> float:
    """100 (value − reference) / reference in %; NaN when the reference is zero or either is not finite."""
    if not (math.isfinite(value) and math.isfinite(reference)) or reference == 0:
        return math.nan
    return 100.0 * (value - reference) / reference


def integral(t: np.ndarray, y: np.ndarray, ok: np.ndarray) -> float:
    """∫ y dt by the trapezoidal rule over the intervals of ``t`` [s] whose both ends are ``ok``."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.asarray(ok, dtype=bool)
    both = ok[1:] & ok[:-1]
    with np.errstate(invalid="ignore"):
        mid = np.where(both, 0.5 * (y[1:] + y[:-1]), 0.0)
    return float(np.sum(mid * np.diff(t)))


def positive(y: np.ndarray) -> np.ndarray:
    """y⁺ = max(y, 0), NaN kept."""
    y = np.asarray(y, dtype=float)
    return np.where(np.isnan(y), np.nan, np.maximum(y, 0.0))
