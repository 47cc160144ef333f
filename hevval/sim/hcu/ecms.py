"""Explicit WL-ECMS (Ambuhl et al.): Willans-line fits of the engine and motor
maps and the two tables of the split rule (30).

Willans lines, at each input-shaft speed w [rad/s]:

* engine:   P_fuel = (P_e + P_0e(w)) / e_e(w)            for 0 < T_e <= T_e,max(w)
* motor:    P_el = P_m / e_m(w) + P_0m(w)                  motoring (T_m > 0)
            P_el = e_g(w) P_m + P_0m(w)                    generating (T_m < 0)

With these lines the ECMS Hamiltonian H = P_fuel + mu P_el is piecewise
linear in the motor torque, so its minimum lies on a corner (Ambuhl's explicit
solution) and the split is two look-up tables over (mu, w):

* ``t_dem_ev``: the demand torque below which EV (clutch open, engine idling)
  costs less than the best HEV split, T*_dem(mu, w);
* ``t_m_hev``: the motor torque of the best HEV split, T*_m,HEV(mu, w):
  T_m,max (assist) when mu < e_m / e_e, T_m,min (charge) when
  mu > 1 / (e_e e_g), 0 (engine only) in between.

The threshold also depends on mu (the issue text writes T*_dem(w)): with the
Willans lines it is the crossing of two lines whose slopes contain mu, so the
table carries mu as a second axis; at a fixed mu it is a function of w alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hevval.core.errors import HevvalInputError
from hevval.models import engine as eng
from hevval.models import motor as mot
from hevval.models.params import RPM, Vehicle

COLUMNS = ["speed_rpm", "mu", "t_dem_ev_Nm", "t_m_hev_Nm", "e_engine", "p0_engine_W",
           "e_motor", "e_generator", "p0_motor_W"]


@dataclass(frozen=True)
class Willans:
    """Willans-line coefficients per speed ``w`` [rad/s]."""

    w: np.ndarray
    e_e: np.ndarray  # engine indicated efficiency (slope^-1) [-]
    p0_e: np.ndarray  # engine offset (friction + pumping) power [W]
    e_m: np.ndarray  # motor efficiency, motoring [-]
    e_g: np.ndarray  # motor efficiency, generating [-]
    p0_m: np.ndarray  # motor no-load loss [W]


@dataclass(frozen=True)
class EcmsTables:
    """T*_dem(mu, w) and T*_m,HEV(mu, w) [N m] on the grid ``mu`` x ``w`` [rad/s]."""

    mu: np.ndarray
    w: np.ndarray
    t_dem_ev: np.ndarray  # shape (mu, w)
    t_m_hev: np.ndarray
    willans: Willans


def willans_fits(veh: Vehicle) -> Willans:
    """Least-squares Willans lines of the fuel map and the motor power map at the engine-map speeds
    from idle to maximum speed (the speeds where the engine can be engaged)."""
    e, m = veh.engine, veh.motor
    ws = e.fuel_map.x[(e.fuel_map.x >= e.idle_speed - 1e-9) & (e.fuel_map.x <= e.max_speed + 1e-9)]
    e_e, p0e, e_m, e_g, p0m = (np.empty(ws.size) for _ in range(5))
    for k, w in enumerate(ws):
        tmax = float(e.full_load(w))
        tq = np.linspace(0.1 * max(tmax, 1.0), max(tmax, 1.0), 20)
        pf = eng.fuel_power(eng.fuel_rate(tq, w, e), e)
        a, b = np.polyfit(w * tq, pf, 1)
        e_e[k], p0e[k] = 1.0 / a, b
        t_hi, t_lo = float(m.max_torque(w)), float(m.min_torque(w))
        tm = np.linspace(0.1, 1.0, 15)
        p_mot = mot.electric_power(tm * t_hi, w, m)
        p_gen = mot.electric_power(tm * t_lo, w, m)
        p_zero = float(mot.electric_power(0.0, w, m))
        # lines through the no-load point: slope by least squares with the offset fixed
        xm, xg = w * tm * t_hi, w * tm * t_lo
        sm = float(np.dot(xm, p_mot - p_zero) / max(np.dot(xm, xm), 1e-9))
        sg = float(np.dot(xg, p_gen - p_zero) / max(np.dot(xg, xg), 1e-9))
        e_m[k], e_g[k], p0m[k] = 1.0 / sm, sg, p_zero
    return Willans(ws, e_e, p0e, e_m, e_g, p0m)


def build_tables(veh: Vehicle, mu_min: float = 1.0, mu_max: float = 5.0, mu_step: float = 0.05) -> EcmsTables:
    """The explicit ECMS tables from the Willans fits (see the module docstring)."""
    wl = willans_fits(veh)
    mus = np.round(np.arange(mu_min, mu_max + 0.5 * mu_step, mu_step), 10)
    p_idle = float(eng.fuel_power(eng.fuel_rate(0.0, veh.engine.idle_speed, veh.engine), veh.engine))
    tdem = np.empty((mus.size, wl.w.size))
    tmh = np.empty_like(tdem)
    for j, w in enumerate(wl.w):
        t_hi, t_lo = float(veh.motor.max_torque(w)), float(veh.motor.min_torque(w))
        ee, eg, em = wl.e_e[j], wl.e_g[j], wl.e_m[j]
        for i, mu in enumerate(mus):
            # HEV corner: assist, engine only or charge
            if mu < em / ee:
                tm = t_hi
            elif mu > 1.0 / (ee * eg):
                tm = t_lo
            else:
                tm = 0.0
            tmh[i, j] = tm
            # EV vs best HEV with T_m = 0 or charging: H_EV = mu (w T / e_m + P0m) + P_idle,
            # H_HEV = (w (T - T_m) + P0e) / e_e + mu (P_el(T_m) ) with P_el on the Willans line
            tm_c = min(tm, 0.0)
            p_el_c = (eg * w * tm_c if tm_c < 0 else 0.0) + wl.p0_m[j]
            b_hev = (wl.p0_e[j] - w * tm_c) / ee + mu * p_el_c
            b_ev = mu * wl.p0_m[j] + p_idle
            slope = w * (mu / em - 1.0 / ee)
            if slope <= 0:
                t_star = t_hi  # electric torque is cheaper at any demand: EV up to the motor's limit
            else:
                t_star = (b_hev - b_ev) / slope
            tdem[i, j] = float(np.clip(t_star, 0.0, t_hi))
    return EcmsTables(mus, wl.w, tdem, tmh, wl)


def tables_path(veh: Vehicle) -> Path:
    from hevval.core.schema import inside

    name = veh.raw.get("ecms", {}).get("tables", "ecms_tables.csv")
    return inside(veh.path, name, "[ecms] tables")  # never written outside the vehicle's folder


def write_tables(veh: Vehicle, path=None) -> Path:
    """Write the tables as long-format CSV beside ``vehicle.toml`` (atomic)."""
    from hevval.core.atomic import write_text

    cfg = veh.raw.get("ecms", {})
    tab = build_tables(veh, cfg.get("mu_min", 1.0), cfg.get("mu_max", 5.0), cfg.get("mu_step", 0.05))
    path = Path(path) if path is not None else tables_path(veh)
    wl = tab.willans
    lines = ["# explicit WL-ECMS tables (hevval ecms-tables): T*_dem(mu, w) and T*_m,HEV(mu, w), eq. (30)",
             "# generated from the engine fuel map and motor power map by Willans-line fits; do not edit",
             ",".join(COLUMNS)]
    for j, w in enumerate(tab.w):
        for i, mu in enumerate(tab.mu):
            lines.append(f"{w / RPM:.6g},{mu:.6g},{tab.t_dem_ev[i, j]:.6g},{tab.t_m_hev[i, j]:.6g},"
                         f"{wl.e_e[j]:.6g},{wl.p0_e[j]:.6g},{wl.e_m[j]:.6g},{wl.e_g[j]:.6g},{wl.p0_m[j]:.6g}")
    write_text(path, "\n".join(lines) + "\n")
    return path


def load_tables(veh: Vehicle) -> EcmsTables:
    """Read the stored tables; a missing or malformed file is a :class:`HevvalInputError`."""
    import pandas as pd

    path = tables_path(veh)
    if not path.exists():
        raise HevvalInputError(path, "ECMS tables not found (run `hevval ecms-tables --vehicle DIR`)")
    try:
        df = pd.read_csv(path, comment="#")
    except (pd.errors.EmptyDataError, pd.errors.ParserError) as e:
        raise HevvalInputError(path, f"not a readable ECMS table: {e}") from None
    missing = [c for c in COLUMNS if c not in df.columns]
    if missing:
        raise HevvalInputError(path, f"missing columns {missing}")
    if df[COLUMNS].isna().any().any():
        raise HevvalInputError(path, "non-numeric or missing values")
    ws = np.unique(df["speed_rpm"].to_numpy(float))
    mus = np.unique(df["mu"].to_numpy(float))
    if len(df) != ws.size * mus.size or ws.size < 2 or mus.size < 2:
        raise HevvalInputError(path, "the table does not fill its mu x speed grid")
    df = df.sort_values(["mu", "speed_rpm"])
    tdem = df["t_dem_ev_Nm"].to_numpy(float).reshape(mus.size, ws.size)
    tmh = df["t_m_hev_Nm"].to_numpy(float).reshape(mus.size, ws.size)
    first = df[df["mu"] == mus[0]]
    wl = Willans(ws * RPM, *(first[c].to_numpy(float) for c in COLUMNS[4:]))
    return EcmsTables(mus, ws * RPM, tdem, tmh, wl)
