r"""Fuel-meter identification: the meter's first-order lag tau [s] and a scale s of
the fuel map (eqs. (2), (3)) that best explain the measured fuel rate:

    tau dm_meas/dt = s m_map(T_e(throttle, w), w) + c - m_meas

(the ``fuel_rate`` check's model, lagged; c [kg/s] the meter's zero offset).  For a fixed
tau the measurement is linear in (s, c); ``scipy.optimize.least_squares`` varies
log tau with the linear pair solved inside (variable projection).  The exact
zero-order-hold lag of :func:`hevval.models.dynamics.first_order_lag` is used, as
for the other lags of the paper ((5), (12)).  A constant clock offset between the
meter's logger and the engine's (the emulated bench has 0.15 s) cannot be told
apart from lag: it ends up in tau.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from hevval.errors import HevvalInputError
from hevval.identify import lsq
from hevval.identify.params import Estimate, Identified

MIN_DURATION = 60.0  # [s]
FUEL_MAP_FILE = "identified_engine_fuel_map.csv"


def _model_rate(run, vehicle) -> np.ndarray:
    from hevval.models import engine

    w = run["engine.speed"]
    return engine.fuel_rate(engine.torque(run["engine.throttle"], w, vehicle.engine), w, vehicle.engine)


def fit_fuel_meter(runs: list[tuple[str, object]], vehicle) -> Identified:
    """tau [s], map scale [-] and meter offset [kg/s] from ``runs`` (name, Run) with the
    engine maps of ``vehicle``."""
    from scipy.optimize import least_squares

    from hevval.models.dynamics import first_order_lag

    data = []
    for name, run in runs:
        missing = run.missing(("engine.throttle", "engine.speed", "engine.fuel_rate"))
        if missing:
            raise HevvalInputError(name, "fuel-meter identification needs " + ", ".join(missing))
        if run.duration < MIN_DURATION:
            raise HevvalInputError(name, f"too short for fuel-meter identification ({run.duration:.0f} s; "
                                         f"needs {MIN_DURATION:.0f} s)")
        model = _model_rate(run, vehicle)
        if np.ptp(model) <= 0.1 * max(np.max(model), 1e-12):
            raise HevvalInputError(name, "too flat: the modelled fuel rate varies by less than 10 % of its "
                                         "maximum; lag not identifiable")
        data.append((name, 1.0 / run.rate, model, np.asarray(run["engine.fuel_rate"], float)))
    y = np.concatenate([d[3] for d in data])
    groups = np.concatenate([np.full(d[2].size, k) for k, d in enumerate(data)])

    def design(log_tau):
        tau = math.exp(log_tau)
        f = np.concatenate([first_order_lag(m, dt, tau, initial=float(m[0])) for _, dt, m, _ in data])
        return np.column_stack([f, np.ones_like(f)])

    def resid(th):
        x = design(th[0])
        return x @ lsq.solve(x, y) - y

    grid = [math.log(t) for t in (0.2, 0.5, 1.0, 2.0, 5.0)]
    start = min(grid, key=lambda g: float(np.sum(resid([g]) ** 2)))
    dt_min = min(d[1] for d in data)
    sol = least_squares(resid, [start], bounds=([math.log(dt_min / 10)], [math.log(60.0)]), diff_step=1e-4)
    lt = float(sol.x[0])
    x = design(lt)
    beta = lsq.solve(x, y)
    e = y - x @ beta
    h = 1e-4
    dcol = (design(lt + h) @ beta - x @ beta) / h
    cov = lsq.sandwich_covariance(np.column_stack([x, dcol]), e, groups=groups)
    s_scale, s_off, s_lt = cov.sigma
    tau = math.exp(lt)
    est = [Estimate("time_constant", tau, "s", tau * math.exp(-lsq.Z95 * s_lt), tau * math.exp(lsq.Z95 * s_lt),
                    note="includes any clock offset between the meter's and the engine's logger"),
           Estimate("map_scale", float(beta[0]), "1", float(beta[0] - lsq.Z95 * s_scale),
                    float(beta[0] + lsq.Z95 * s_scale)),
           Estimate("meter_offset", float(beta[1]) * 1e3, "g/s", float(beta[1] - lsq.Z95 * s_off) * 1e3,
                    float(beta[1] + lsq.Z95 * s_off) * 1e3)]
    notes = [f"intervals from batches of {cov.batch} samples"]
    return Identified("fuel_meter", [d[0] for d in data], est, notes)


def identify_fuel_meter(runs, base=None):
    """(sections, files, Identified): the base with its fuel map scaled and a ``[fuel_meter]``
    section (``time_constant_s``) that the fuel_rate check applies to its model."""
    from hevval.errors import read_toml
    from hevval.models.params import RPM, load_vehicle

    if base is None:
        raise HevvalInputError(runs[0][0], "fuel-meter needs --base: its engine maps make the modelled fuel rate")
    veh = load_vehicle(base)
    if veh.engine is None:
        raise HevvalInputError(base, "--base has no [engine] section")
    ident = fit_fuel_meter(runs, veh)
    s = ident.get("map_scale").value
    fm = veh.engine.fuel_map
    lines = ["speed_rpm,torque_Nm,fuel_rate_g_per_s"]
    for i, w in enumerate(fm.x):
        for j, t in enumerate(fm.y):
            lines.append(f"{w / RPM:.6g},{t:.6g},{fm.z[i, j] * s * 1e3:.8g}")
    engine = dict(read_toml(Path(base) / "vehicle.toml", "vehicle file")["engine"])
    engine["fuel_map"] = FUEL_MAP_FILE
    sections = {"engine": engine, "fuel_meter": {"time_constant_s": ident.get("time_constant").value}}
    return sections, {FUEL_MAP_FILE: "\n".join(lines) + "\n"}, ident
