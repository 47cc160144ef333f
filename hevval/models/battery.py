"""R-int battery model: terminal voltage (8), charge/discharge resistance (9),
current from power (10), state of charge by coulomb counting (11).

Sign convention (the paper's, for the SOC integral): current and power are
**positive when charging**.  Units: current [A], voltage [V], power [W],
SOC 0..1, capacity [A s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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


# -- RC equivalent circuits (rc1, rc2) ---------------------------------------------------
#
# V_b = V_oc(SOC) + R_0(SOC, sign I) I + sum_k v_k,   tau_k dv_k/dt = R_k(SOC, sign I) I - v_k
#
# (current + charging, as in eq. (8)).  The R-int model of eq. (8) is the case of no branches.
# The ``[battery] table`` holds V_oc and R_0 (charge and discharge columns, eq. (9)); an RC
# model adds ``rc_table`` with R_k per SOC and the scalar time constants ``tau<k>_s``.

MODELS = ("rint", "rc1", "rc2")


def n_branches(model: str) -> int:
    """Number of RC branches of a battery model name (``rint`` 0, ``rc1`` 1, ``rc2`` 2)."""
    return MODELS.index(model)


@dataclass(frozen=True)
class RcBranches:
    """The RC branches of a battery: R_k(SOC) [ohm] (charge and discharge) and tau_k [s]."""

    soc: np.ndarray  # axis [-]
    r_charge: tuple  # one array per branch [ohm]
    r_discharge: tuple
    tau: tuple  # one time constant per branch [s]

    @property
    def model(self) -> str:
        return MODELS[len(self.tau)]


def branch_input(current, soc, r_soc, r_charge, r_discharge) -> np.ndarray:
    """R_k(SOC, sign I) I [V]: what drives a branch to its steady-state voltage."""
    i = np.asarray(current, dtype=float)
    r = np.where(i > 0, np.interp(soc, r_soc, r_charge), np.interp(soc, r_soc, r_discharge))
    return r * i


def foh_coefficients(dt: float, tau: float) -> tuple[float, float, float]:
    """(a, b0, b1) of the exact discretisation of tau dv/dt = u - v for u linear between samples.

    v[k+1] = a v[k] + b0 u[k] + b1 u[k+1] with a = exp(-dt/tau),
    b1 = 1 - (tau/dt)(1 - a), b0 = 1 - a - b1: the first-order-hold solution,
    exact at the samples for any tau (no Euler step, no stiffness limit).
    """
    a = math.exp(-dt / tau)
    b1 = 1.0 - (tau / dt) * (1.0 - a)
    return a, 1.0 - a - b1, b1


def rc_filter(u, dt: float, tau: float, v0: float = 0.0) -> np.ndarray:
    """Branch voltage v [V] of tau dv/dt = u - v on a uniform grid (step ``dt`` [s]), u [V]
    linear between samples, v[0] = ``v0``; exact at the samples (:func:`foh_coefficients`).
    ``u`` may be 2-D (samples x columns): each column is filtered."""
    from scipy.signal import lfilter

    u = np.asarray(u, dtype=float)
    a, b0, b1 = foh_coefficients(dt, tau)
    # lfilter's state before v[1] is what v[0] and u[0] contribute: a v[0] + b0 u[0]
    zi = a * v0 + b0 * u[:1]
    out = lfilter([b1, b0], [1.0, -a], u[1:], axis=0, zi=zi)[0]
    first = np.full((1,) + u.shape[1:], float(v0))
    return np.concatenate([first, out])


def uniform_step(t) -> float:
    """The step [s] of a uniform time grid; raises ValueError on a non-uniform one."""
    t = np.asarray(t, dtype=float)
    d = np.diff(t)
    dt = float(np.median(d))
    if d.size and np.max(np.abs(d - dt)) > 1e-6 * max(dt, 1e-9) + 1e-9:
        raise ValueError("RC battery models need a uniform time grid")
    return dt


def rc_terminal_voltage(t, current, soc, p: BatteryParams, rc: RcBranches) -> np.ndarray:
    """V_b [V] of an RC pack: V_oc(SOC) + R_0(SOC, sign I) I + sum_k v_k, branches at rest at t[0].

    ``p`` holds V_oc and R_0 (its charge/discharge resistance columns), ``rc`` the branches.
    """
    i = np.asarray(current, dtype=float)
    v = terminal_voltage(i, soc, p)
    dt = uniform_step(t)
    for rc_c, rd, tau in zip(rc.r_charge, rc.r_discharge, rc.tau):
        v = v + rc_filter(branch_input(i, soc, rc.soc, rc_c, rd), dt, tau)
    return v


def read_branches(raw_battery: dict, vehicle_toml) -> RcBranches | None:
    """The RC branches named by a ``[battery]`` table (``model``, ``rc_table``, ``tau<k>_s``).

    ``None`` for ``model = "rint"`` (the default).  Problems raise
    :class:`~hevval.core.errors.HevvalInputError` naming ``vehicle_toml`` or the CSV.
    """
    from pathlib import Path

    from hevval.core.errors import HevvalInputError
    from hevval.models.params import _read_table

    path = Path(vehicle_toml)
    model = raw_battery.get("model", "rint")
    if model not in MODELS:
        raise HevvalInputError(path, f"[battery] model = {model!r}: expected one of {', '.join(MODELS)}")
    n = n_branches(model)
    if n == 0:
        return None
    name = raw_battery.get("rc_table")
    if not isinstance(name, str):
        raise HevvalInputError(path, f"[battery] model = {model!r} needs 'rc_table' naming the branch CSV")
    cols = [f"r{k}_{s}_ohm" for k in range(1, n + 1) for s in ("charge", "discharge")]
    csv = path.parent / name
    tab = _read_table(csv, ["soc"] + cols)
    if np.any(np.diff(tab["soc"]) <= 0):
        raise HevvalInputError(csv, "axis 'soc' is not strictly increasing")
    for c in cols:
        if np.any(tab[c] < 0):
            raise HevvalInputError(csv, f"column '{c}' must not be negative")
    taus = []
    for k in range(1, n + 1):
        tau = raw_battery.get(f"tau{k}_s")
        if isinstance(tau, bool) or not isinstance(tau, (int, float)) or not tau > 0:
            raise HevvalInputError(path, f"[battery] model = {model!r} needs a positive 'tau{k}_s'")
        taus.append(float(tau))
    return RcBranches(soc=tab["soc"], r_charge=tuple(tab[f"r{k}_charge_ohm"] for k in range(1, n + 1)),
                      r_discharge=tuple(tab[f"r{k}_discharge_ohm"] for k in range(1, n + 1)), tau=tuple(taus))


def branches_of(vehicle) -> RcBranches | None:
    """The RC branches selected by a loaded vehicle's ``[battery] model`` (``None`` for rint); an
    in-memory vehicle's own :attr:`~hevval.models.params.Vehicle.rc` when it has them."""
    if getattr(vehicle, "rc", None) is not None:
        return vehicle.rc
    return read_branches(vehicle.raw.get("battery", {}) or {}, vehicle.path or "vehicle.toml")


def model_voltage(t, current, soc, vehicle) -> np.ndarray:
    """Terminal voltage [V] by the battery model the vehicle selects (eq. (8) for rint)."""
    rc = branches_of(vehicle)
    if rc is None:
        return terminal_voltage(current, soc, vehicle.battery)
    return rc_terminal_voltage(t, current, soc, vehicle.battery, rc)
