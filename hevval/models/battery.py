"""R-int battery model: terminal voltage (8), charge/discharge resistance (9),
current from power (10), state of charge by coulomb counting (11).

Sign convention (the paper's, for the SOC integral): current and power are
**positive when charging**.  Units: current [A], voltage [V], power [W],
SOC 0..1, capacity [A s].
"""

from __future__ import annotations

import numpy as np

from hevval.models.params import BatteryParams


def open_circuit_voltage(soc, p: BatteryParams) -> np.ndarray:
    """V_oc(SOC) [V] by linear interpolation in the pack table."""
    return np.interp(soc, p.soc, p.ocv)


def internal_resistance(soc, current, p: BatteryParams) -> np.ndarray:
    """R(SOC, sign of I) [ohm], eq. (9): the charge resistance for I > 0, discharge otherwise."""
    r_chg = np.interp(soc, p.soc, p.r_charge)
    r_dis = np.interp(soc, p.soc, p.r_discharge)
    return np.where(np.asarray(current) > 0, r_chg, r_dis)


def terminal_voltage(current, soc, p: BatteryParams) -> np.ndarray:
    """V_b = V_oc(SOC) + R(SOC, I) I, eq. (8) (charging raises the terminal voltage)."""
    i = np.asarray(current, dtype=float)
    return open_circuit_voltage(soc, p) + internal_resistance(soc, i, p) * i


def current_from_power(power, soc, p: BatteryParams) -> np.ndarray:
    """Current [A] that delivers terminal power ``power`` [W, + charging], eq. (10).

    From P = V_b I = V_oc I + R I^2:  I = (-V_oc + sqrt(V_oc^2 + 4 R P)) / (2 R),
    the root continuous through P = 0.  A discharge demand beyond the pack's
    maximum power V_oc^2 / (4 R) is clipped to the current of that maximum,
    I = -V_oc / (2 R).
    """
    pw = np.asarray(power, dtype=float)
    voc = open_circuit_voltage(soc, p)
    r = internal_resistance(soc, pw, p)  # sign of I equals sign of P
    disc = np.maximum(voc * voc + 4.0 * r * pw, 0.0)
    return (-voc + np.sqrt(disc)) / (2.0 * r)


def soc_from_current(t, current, soc0: float, p: BatteryParams) -> np.ndarray:
    """SOC(t) = SOC0 + (1/Q) int eta_c I dt, eq. (11), by the trapezoidal rule.

    ``t`` [s], ``current`` [A, + charging]; the coulombic efficiency eta_c
    applies to charging current only (discharge counts fully).
    """
    i = np.asarray(current, dtype=float)
    i_eff = np.where(i > 0, p.coulombic_efficiency * i, i)
    charge = np.concatenate([[0.0], np.cumsum(0.5 * (i_eff[1:] + i_eff[:-1]) * np.diff(np.asarray(t, dtype=float)))])
    return soc0 + charge / p.capacity
