r"""Fuel-meter identification: the meter's first-order lag tau [s], its dead time d [s]
and a scale s of the fuel map (eqs. (2), (3)) that best explain the measured fuel rate:

    tau dm_meas/dt (t) = s m_map(T_e(throttle, w), w)(t - d) + c - m_meas(t)

(the ``fuel_rate`` check's model, delayed and lagged; c [kg/s] the meter's zero offset).
The dead time holds the fuel line's transport and any constant offset between the meter's
logger clock and the engine's (the emulated bench's DAQ runs 0.15 s apart): fitted as a lag
instead, it biases the map scale (3 % on the bench's 0.455 s meter).  For fixed (tau, d) the
measurement is linear in (s, c); ``scipy.optimize.least_squares`` varies (log tau, d) with
the linear pair solved inside (variable projection).  The exact zero-order-hold lag of
:func:`hevval.models.dynamics.first_order_lag` is used, as for the other lags of the paper
((5), (12)), and the fractional delay of :func:`hevval.models.dynamics.dead_time`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from hevval.core.errors import HevvalInputError
from hevval.identify import lsq
from hevval.identify.params import Estimate, Identified

MIN_DURATION = 60.0  # [s]
MAX_DEAD_TIME = 5.0  # [s]
FUEL_MAP_FILE = "identified_engine_fuel_map.csv"


def _model_rate(run, vehicle) -> np.ndarray:
    from hevval.models import engine

    w = run["engine.speed"]
    return engine.fuel_rate(engine.torque(run["engine.throttle"], w, vehicle.engine), w, vehicle.engine)


def fit_fuel_meter(runs: list[tuple[str, object]], vehicle) -> Identified:
    """tau [s], map scale [-] and meter offset [kg/s] from ``runs`` (name, Run) with the
    engine maps of ``vehicle``."""
    from scipy.optimize import least_squares

    from hevval.models.dynamics import dead_time, first_order_lag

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

    def design(th):
        tau, delay = math.exp(th[0]), th[1]
        f = np.concatenate([first_order_lag(dead_time(m, dt, delay), dt, tau, initial=float(m[0]))
                            for _, dt, m, _ in data])
        return np.column_stack([f, np.ones_like(f)])

    def resid(th):
        x = design(th)
        return x @ lsq.solve(x, y) - y

    grid = [(math.log(t), d) for t in (0.2, 0.5, 1.0, 2.0, 5.0) for d in (0.0, 0.2, 0.5, 1.0)]
    start = min(grid, key=lambda g: float(np.sum(resid(g) ** 2)))
    dt_min = min(d[1] for d in data)
    sol = least_squares(resid, list(start), bounds=([math.log(dt_min / 10), 0.0], [math.log(60.0), MAX_DEAD_TIME]),
                        diff_step=1e-4)
    th = [float(v) for v in sol.x]
    x = design(th)
    beta = lsq.solve(x, y)
    e = y - x @ beta
    h = 1e-4
    dcols = [(design([th[0] + h, th[1]]) @ beta - x @ beta) / h, (design([th[0], th[1] + h]) @ beta - x @ beta) / h]
    cov = lsq.sandwich_covariance(np.column_stack([x, *dcols]), e, groups=groups)
    s_scale, s_off, s_lt, s_d = cov.sigma
    tau, delay = math.exp(th[0]), th[1]
    est = [Estimate("time_constant", tau, "s", tau * math.exp(-lsq.Z95 * s_lt), tau * math.exp(lsq.Z95 * s_lt)),
           Estimate("dead_time", delay, "s", max(delay - lsq.Z95 * s_d, 0.0), delay + lsq.Z95 * s_d,
                    note="the fuel line's transport and any clock offset between the meter's and the engine's logger"),
           Estimate("map_scale", float(beta[0]), "1", float(beta[0] - lsq.Z95 * s_scale),
                    float(beta[0] + lsq.Z95 * s_scale)),
           Estimate("meter_offset", float(beta[1]) * 1e3, "g/s", float(beta[1] - lsq.Z95 * s_off) * 1e3,
                    float(beta[1] + lsq.Z95 * s_off) * 1e3)]
    notes = [f"intervals from batches of {cov.batch} samples"]
    return Identified("fuel_meter", [d[0] for d in data], est, notes)


def identify_fuel_meter(runs, base=None):
    """(sections, files, Identified): the base with its fuel map scaled and a ``[fuel_meter]``
    section (``time_constant_s``, ``dead_time_s``) that the fuel_rate check applies to its model."""
    from hevval.core.errors import read_toml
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
    sections = {"engine": engine, "fuel_meter": {"time_constant_s": ident.get("time_constant").value,
                                                  "dead_time_s": ident.get("dead_time").value}}
    return sections, {FUEL_MAP_FILE: "\n".join(lines) + "\n"}, ident
