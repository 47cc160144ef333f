"""The energy-management study of issue 13: the paper's Table 4 extended with DP and a rule
baseline, over several cycles.

Per cycle:

* **DP** (:mod:`hevval.ems.dp`) on the backward model, 301 SOC x all gears x 41 splits
  (+ EV), final SOC within +-0.0005 of the start;
* **T-ECMS** (29), **WL-ECMS** (30) and the **rule** baseline in the closed-loop simulator,
  each with its own mu* from the middle-point search (charge sustaining within 0.5 % SOC,
  :func:`hevval.sim.simulate.find_mu`) and the PI adaptation (31) on (``adapt=False``
  turns it off).

Fuel is compared charge-sustaining: every strategy's fuel is corrected by the change of
chemical energy in the pack, Delta E = Delta SOC Q V_oc(SOC_0), valued at the T-ECMS
mu* of the cycle (m_corr = m - mu_ref Delta E / LHV), the same correction for all four
so that it cannot favour one; the uncorrected fuel is kept beside it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from hevval.models.params import Vehicle

ONLINE = ("t_ecms", "wl_ecms", "rule")
STRATEGY_NAME = {"t_ecms": "t-ecms", "wl_ecms": "wl-ecms", "rule": "rule", "t_ecms_map": "t-ecms-map"}
LABEL = {"dp": "DP", "t_ecms": "T-ECMS", "wl_ecms": "WL-ECMS", "rule": "rule", "t_ecms_map": "T-ECMS map"}


@dataclass
class CycleStudy:
    cycle: str
    strategies: dict  # key -> dict of figures (JSON-ready)
    dp_grid: dict
    dp_time_s: float
    traces: dict = field(default_factory=dict)  # key -> dict of 1 Hz arrays for the plots
    backward_t_ecms: dict = field(default_factory=dict)  # T-ECMS on the DP's backward model

    def to_json(self) -> dict:
        return {"cycle": self.cycle, "strategies": self.strategies, "dp_grid": self.dp_grid,
                "dp_time_s": self.dp_time_s, "backward_t_ecms": self.backward_t_ecms}


def _litres(kg: float, veh: Vehicle, dist_m: float) -> float:
    return kg / veh.engine.fuel_density * 1000.0 / max(dist_m / 1e5, 1e-12)


def _delta_e(dsoc: float, veh: Vehicle, soc0: float) -> float:
    """Chemical energy change of the pack [J] for a SOC change ``dsoc``."""
    b = veh.battery
    return dsoc * b.capacity * float(np.interp(soc0, b.soc, b.ocv))


def closed_loop_energy(res, veh: Vehicle) -> dict:
    """Where a closed-loop run's fuel went [MJ]: fuel, engine shaft work, fuel burnt with the
    clutch not locked (idling, engagements, shifts), the motor's regenerated mechanical energy,
    the brake's, and the mean engine efficiency (shaft / fuel)."""
    run, en = res.run, res.summary.energy
    dt = float(np.median(np.diff(run.t)))
    mf = run["engine.fuel_rate"] * veh.engine.fuel_lhv
    p_m = run["motor.torque"] * run["motor.speed"]
    shaft = en["fuel_chemical"] - en["engine_loss"]
    return {"fuel": en["fuel_chemical"] / 1e6, "engine_shaft": shaft / 1e6,
            "fuel_clutch_not_locked": float(np.sum(mf[run["clutch.state"] != 2]) * dt / 1e6),
            "regenerated": float(-np.sum(np.minimum(p_m, 0.0)) * dt / 1e6), "brake": en["brake"] / 1e6,
            "engine_efficiency": shaft / max(en["fuel_chemical"], 1e-9)}


def dp_energy(dp, veh: Vehicle) -> dict:
    """The same quantities as :func:`closed_loop_energy` for the DP trajectory (clutch not locked:
    EV steps and launch slip below idle speed)."""
    lhv = veh.engine.fuel_lhv
    fuel_j = np.asarray(dp.fuel_step) * lhv
    shaft = float(np.sum(dp.t_e * dp.w_e) * dp.dt)
    open_ = dp.ev | (dp.w_in < veh.engine.idle_speed)
    p_m = dp.t_m * dp.w_in
    return {"fuel": float(fuel_j.sum()) / 1e6, "engine_shaft": shaft / 1e6,
            "fuel_clutch_not_locked": float(fuel_j[open_].sum()) / 1e6,
            "regenerated": float(-np.sum(np.minimum(p_m, 0.0)) * dp.dt) / 1e6, "brake": None,
            "engine_efficiency": shaft / max(float(fuel_j.sum()), 1e-9)}


def study_cycle(cycle, veh: Vehicle, soc0: float = 0.6, soc_points: int = 301, n_splits: int = 41,
                adapt: bool = True, timing: bool = True, dt: float = 0.01, extra: tuple = ()) -> CycleStudy:
    """DP and the three online strategies on one cycle (see the module docstring); ``extra``:
    more online strategies by key (``"t_ecms_map"``: T-ECMS on the regulated shift map)."""
    from hevval.ems.backward import control_table
    from hevval.ems.backward_ecms import t_ecms_backward
    from hevval.ems.dp import solve
    from hevval.sim import layout as L
    from hevval.sim.cycles import Cycle, load_cycle
    from hevval.sim.hcu.registry import strategy_id
    from hevval.sim.simulate import find_mu, setup, simulate

    cyc = cycle if isinstance(cycle, Cycle) else load_cycle(cycle)
    table = control_table(cyc, veh, n_splits=n_splits)
    dp = solve(table, veh, soc0=soc0, soc_points=soc_points, cycle_name=cyc.name)
    bw_fuel, bw_soc, bw_mu = t_ecms_backward(table, veh, soc0=soc0)
    base = setup(veh, soc0=soc0, dt=dt)
    if not adapt:
        base = base.with_params(mu_adapt=0.0)
    raw, traces = {}, {}
    for key in ONLINE + tuple(extra):
        st = base.with_params(ems_strategy=strategy_id(STRATEGY_NAME[key]))
        t0 = time.perf_counter()
        mu, _ = find_mu(cyc, st)
        t_search = time.perf_counter() - t0
        res = simulate(cyc, st, soc0=soc0, mu=mu, dt=dt, adapt=adapt)
        s = res.summary
        entry = {"fuel_kg": s.fuel_kg, "distance_m": s.distance_km * 1e3, "delta_soc": s.soc_final - s.soc0,
                 "soc_final": s.soc_final, "mu": mu, "n_shifts": s.n_shifts, "n_engagements": s.n_engagements,
                 "mu_search_s": t_search, "energy_MJ": closed_loop_energy(res, veh)}
        if timing:
            from hevval.ems.timing import inputs_from_run, time_per_step

            X = inputs_from_run(res.run, st, veh)
            entry["time_per_step_s"] = time_per_step(int(st.P[L.P_EMS_STRATEGY]), X, st)
            if key == "t_ecms":
                from hevval.ems.timing import numpy_t_ecms_time, search_time

                entry["numpy_vectorised_time_per_step_s"] = numpy_t_ecms_time(X, veh)
                entry["search_time_per_propelling_step_s"] = {str(g): search_time(X, veh, g)
                                                              for g in (10.0, 2.5, 1.0)}
        raw[key] = entry
        run = res.run
        every = max(int(round(1.0 / dt)), 1)
        locked = (run["clutch.state"] == 2) & (run["engine.torque"] > 0)
        traces[key] = {"t": run.t[::every], "soc": run["battery.soc"][::every],
                       "engine_speed": run["engine.speed"][locked][::every],
                       "engine_torque": run["engine.torque"][locked][::every],
                       "gear": run["amt.gear"][::every], "speed": run["vehicle.speed"][::every]}
    mu_ref = raw["t_ecms"]["mu"]
    lhv = veh.engine.fuel_lhv
    out = {}
    dp_entry = {"fuel_kg": dp.fuel_kg, "distance_m": dp.distance_m, "delta_soc": dp.delta_soc,
                "soc_final": float(dp.soc[-1]), "mu": None, "time_per_step_s": dp.time_s / dp.control.size,
                "capped_steps": dp.capped_steps, "energy_MJ": dp_energy(dp, veh)}
    traces["dp"] = {"t": np.arange(dp.soc.size) * dp.dt, "soc": dp.soc,
                    "engine_speed": dp.w_e[~dp.ev & (dp.t_e > 0)], "engine_torque": dp.t_e[~dp.ev & (dp.t_e > 0)],
                    "gear": dp.gear, "speed": dp.v}
    bw = {"fuel_kg": bw_fuel, "distance_m": dp.distance_m, "delta_soc": bw_soc - soc0, "mu": bw_mu}
    for key, e in (("dp", dp_entry), *raw.items(), ("backward_t_ecms", bw)):
        corr = -mu_ref * _delta_e(e["delta_soc"], veh, soc0) / lhv
        e["fuel_l_per_100km_raw"] = _litres(e["fuel_kg"], veh, e["distance_m"])
        e["fuel_l_per_100km"] = _litres(e["fuel_kg"] + corr, veh, e["distance_m"])
        e["soc_correction_kg"] = corr
        out[key] = e
    ref = out["t_ecms"]["fuel_l_per_100km"]
    for e in out.values():
        e["relative_to_t_ecms"] = e["fuel_l_per_100km"] / ref - 1.0
    backward = out.pop("backward_t_ecms")
    backward["relative_to_dp"] = backward["fuel_l_per_100km"] / out["dp"]["fuel_l_per_100km"] - 1.0
    out["dp"]["note"] = "mu: none (DP has no equivalence factor); time_per_step_s: DP time / cycle steps"
    return CycleStudy(cyc.name, out, {"soc_points": dp.soc_points, "gears": dp.n_gears, "splits": dp.n_splits},
                      dp.time_s, traces, backward)


def average(studies: list[CycleStudy]) -> dict:
    """Per strategy: the mean over cycles of fuel, |Delta SOC|, time per step, mu; fuel relative to T-ECMS."""
    out = {}
    for key in ("dp",) + ONLINE + tuple(k for k in studies[0].strategies if k not in ONLINE + ("dp",)):
        rows = [s.strategies[key] for s in studies]
        fuel = float(np.mean([r["fuel_l_per_100km"] for r in rows]))
        out[key] = {"fuel_l_per_100km": fuel,
                    "fuel_l_per_100km_raw": float(np.mean([r["fuel_l_per_100km_raw"] for r in rows])),
                    "delta_soc": float(np.mean([r["delta_soc"] for r in rows])),
                    "max_abs_delta_soc": float(np.max([abs(r["delta_soc"]) for r in rows])),
                    "time_per_step_s": float(np.mean([r["time_per_step_s"] for r in rows if "time_per_step_s" in r]))
                    if any("time_per_step_s" in r for r in rows) else None,
                    "mu": None if key == "dp" else float(np.mean([r["mu"] for r in rows]))}
    ref = out["t_ecms"]["fuel_l_per_100km"]
    for e in out.values():
        e["relative_to_t_ecms"] = e["fuel_l_per_100km"] / ref - 1.0
    out["dp"]["relative_to_dp"] = 0.0
    out["t_ecms"]["relative_to_dp"] = out["t_ecms"]["fuel_l_per_100km"] / out["dp"]["fuel_l_per_100km"] - 1.0
    bws = [s.backward_t_ecms for s in studies if s.backward_t_ecms]
    if bws:
        out["backward_t_ecms"] = {"fuel_l_per_100km": float(np.mean([b["fuel_l_per_100km"] for b in bws])),
                                  "relative_to_dp": float(np.mean([b["fuel_l_per_100km"] for b in bws]))
                                  / out["dp"]["fuel_l_per_100km"] - 1.0}
    if out["t_ecms"]["time_per_step_s"] and out["wl_ecms"]["time_per_step_s"]:
        out["wl_ecms"]["time_relative_to_t_ecms"] = out["wl_ecms"]["time_per_step_s"] / out["t_ecms"]["time_per_step_s"]
    return out


def run_study(cycles, vehicle=None, soc0: float = 0.6, adapt: bool = True, timing: bool = True,
              progress=None, extra: tuple = ()) -> tuple[list[CycleStudy], dict]:
    """The study over ``cycles`` (names or :class:`~hevval.sim.cycles.Cycle`): (per cycle, JSON document)."""
    from hevval.models.params import default_vehicle_dir, load_vehicle

    veh = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle or default_vehicle_dir())
    studies = []
    for c in cycles:
        studies.append(study_cycle(c, veh, soc0=soc0, adapt=adapt, timing=timing, extra=extra))
        if progress:
            progress(studies[-1])
    doc = {"cycles": [s.to_json() for s in studies], "average": average(studies),
           "soc_correction": "fuel_l_per_100km is charge-sustaining: fuel - mu_ref dSOC Q V_oc(SOC0) / LHV with "
                             "mu_ref the cycle's T-ECMS mu*, the same for all strategies; fuel_l_per_100km_raw without",
           "time_per_step": "thread CPU time of one strategy step replayed over a recorded run's inputs"}
    return studies, doc


def table_lines(doc: dict) -> list[str]:
    """Table 4 as text: fuel (charge-sustaining) per cycle and strategy, relative to T-ECMS, time per step."""
    keys = ("dp",) + ONLINE
    head = f"{'cycle':<16}" + "".join(f"{LABEL[k]:>12}" for k in keys)
    lines = ["fuel L/100 km (SOC-corrected; final SOC change in brackets)", head]
    for c in doc["cycles"] + [{"cycle": "average", "strategies": doc["average"]}]:
        s = c["strategies"]
        lines.append(f"{c['cycle']:<16}" + "".join(f"{s[k]['fuel_l_per_100km']:>12.2f}" for k in keys))
        if c["cycle"] != "average":
            lines.append(f"{'':<16}" + "".join(f"{'(' + format(s[k]['delta_soc'], '+.4f') + ')':>12}" for k in keys))
    a = doc["average"]
    lines.append(f"{'vs T-ECMS':<16}" + "".join(f"{100 * a[k]['relative_to_t_ecms']:>11.1f}%" for k in keys))
    if "backward_t_ecms" in a:
        lines.append("T-ECMS on the DP's backward model (own mu*): " + ", ".join(
            f"{c['cycle']} {c['backward_t_ecms']['fuel_l_per_100km']:.2f} ({100 * c['backward_t_ecms']['relative_to_dp']:+.2f} % vs DP)"
            for c in doc["cycles"]) + f"; average {100 * a['backward_t_ecms']['relative_to_dp']:+.2f} %")
        lines.append(f"closed-loop T-ECMS vs DP: {100 * a['t_ecms']['relative_to_dp']:+.1f} % on average")
    if a["t_ecms"]["time_per_step_s"] is not None:
        lines.append(f"{'us per step':<16}{'':>12}" + "".join(f"{1e6 * a[k]['time_per_step_s']:>12.3f}" for k in ONLINE))
    return lines
