"""Closed-loop simulation of the bus over a drive cycle: the library entry point.

``simulate(cycle, vehicle, soc0=0.6, mu="auto"|float, dt=0.01, rate=100)``
returns a :class:`SimResult` holding the simulated :class:`~hevval.core.run.Run`
(every canonical channel, :mod:`hevval.core.channels`) and a :class:`Summary`
(fuel, SOC, shifts, engagements, tracking error, energy balance).

``mu="auto"`` finds the equivalence factor mu* of the cycle by the
middle-point (bisection) method on the final SOC, with the online PI
adaptation (31) active, so that the run ends charge-sustaining.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from hevval.core.errors import HevvalInputError
from hevval.models.params import RPM, Vehicle, default_vehicle_dir, load_vehicle
from hevval.sim import layout as L
from hevval.sim.cycles import Cycle, load_cycle

SOC_TOLERANCE = 0.005  # |SOC_end - SOC_0| accepted by --mu auto (absolute)


# -- parameters --------------------------------------------------------------------------

def _sec(veh: Vehicle, name: str) -> dict:
    s = veh.raw.get(name, {})
    if not isinstance(s, dict):
        raise HevvalInputError(veh.path, f"[{name}] must be a table")
    return s


@functools.lru_cache(maxsize=1)
def _reference_doc() -> dict:
    """The reference bus's ``vehicle.toml``: the simulator's defaults (the code has none)."""
    import tomllib

    return tomllib.loads((default_vehicle_dir() / "vehicle.toml").read_text(encoding="utf-8"))


def _value(veh: Vehicle, sec: str, key: str):
    """``[sec] key`` of the vehicle, else of the reference bus (the one source of defaults)."""
    s = _sec(veh, sec)
    if key in s:
        return s[key]
    ref = _reference_doc().get(sec, {})
    if key not in ref:  # a key the code reads must be in the reference file (tests/test_sim_defaults.py)
        raise KeyError(f"[{sec}] {key}: no default in the reference vehicle.toml")
    return ref[key]


def _num(veh: Vehicle, sec: str, key: str, lo: float | None = None, hi: float | None = None) -> float:
    v = _value(veh, sec, key)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise HevvalInputError(veh.path, f"[{sec}] '{key}' must be a number, got {v!r}")
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise HevvalInputError(veh.path, f"[{sec}] '{key}' = {v} outside [{lo}, {hi}]")
    return float(v)


def _lines(veh: Vehicle, sec: str, key: str) -> np.ndarray:
    try:
        return np.asarray(_value(veh, sec, key), float)
    except (TypeError, ValueError):
        raise HevvalInputError(veh.path, f"[{sec}] '{key}' must be a list of numbers") from None


def _text(veh: Vehicle, sec: str, key: str) -> str:
    v = _value(veh, sec, key)
    if not isinstance(v, str):
        raise HevvalInputError(veh.path, f"[{sec}] '{key}' must be a name, got {v!r}")
    return v


def _driveline_model(veh: Vehicle) -> float:
    """``[driveline] model``: 0.0 rigid shafts, 1.0 the compliant shaft with backlash (hevval/sim/shaft.py)."""
    m = _text(veh, "driveline", "model")
    if m not in ("rigid", "compliant"):
        raise HevvalInputError(veh.path, f"[driveline] 'model' must be \"rigid\" or \"compliant\", got {m!r}")
    return 0.0 if m == "rigid" else 1.0


def _strategy(veh: Vehicle) -> int:
    """The id of ``[ems] strategy``, :mod:`hevval.sim.hcu.strategy`."""
    from hevval.sim.hcu.registry import strategy_id

    return strategy_id(_text(veh, "ems", "strategy"), veh.path)


def _soc_ref(veh: Vehicle, soc0: float) -> float:
    """``[hcu] soc_ref``, the charge-sustaining target of (31); without it the run's initial SOC."""
    v = _sec(veh, "hcu").get("soc_ref")
    if v is None:
        return soc0
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
        raise HevvalInputError(veh.path, f"[hcu] 'soc_ref' must be a number in [0, 1], got {v!r}")
    return float(v)


def _flag(veh: Vehicle, sec: str, key: str) -> float:
    v = _value(veh, sec, key)
    if not isinstance(v, bool):
        raise HevvalInputError(veh.path, f"[{sec}] '{key}' must be true or false, got {v!r}")
    return 1.0 if v else 0.0


@dataclass
class SimSetup:
    """Everything the compiled loop needs: the parameter vector and the tables."""

    name: str
    fuel_density: float  # [kg/m^3]
    fuel_lhv: float  # [J/kg]
    P: np.ndarray
    arrays: tuple
    stable_dt: float

    def with_params(self, **kw) -> "SimSetup":
        P = self.P.copy()
        for k, v in kw.items():
            P[L.PARAMS.index(k)] = v
        return replace(self, P=P)

    def table(self, name: str) -> np.ndarray:
        """The table called ``name`` (:data:`hevval.sim.layout.TABLES`)."""
        return self.arrays[L.TABLE_NAMES.index(name)]

    def with_tables(self, **kw) -> "SimSetup":
        """A copy with the named tables replaced (same shapes; stored C-contiguous float64)."""
        arrays = list(self.arrays)
        for k, v in kw.items():
            i = L.TABLE_NAMES.index(k)
            a = np.array(v, dtype=np.float64, order="C", copy=True)
            if a.shape != arrays[i].shape:
                raise ValueError(f"table {k}: shape {a.shape}, expected {arrays[i].shape}")
            arrays[i] = a
        return replace(self, arrays=tuple(arrays))


def setup(vehicle: Vehicle | str | None = None, soc0: float = 0.6, dt: float = 0.01,
          calibration: Vehicle | None = None) -> SimSetup:
    """Parameter vector and tables of ``vehicle`` (a :class:`Vehicle`, a directory, or the reference bus).

    ``calibration``: the vehicle the HCU was calibrated on, when it is not the
    plant itself (the emulated bench runs a perturbed plant under the nominal
    HCU): the ECMS tables are then that vehicle's, checked against its maps.

    A directory's setup is cached (:mod:`hevval.sim.cache`) under a digest of every file its
    ``vehicle.toml`` names, wherever it lies, and of the simulator's and models' code, so a
    repeated simulation skips parsing the maps and checking the ECMS tables; any change of an
    input makes a new digest, so a hit stands for inputs that passed every check.  Only a
    vehicle that loaded without error is ever cached; the run options are checked every time.
    """
    if isinstance(vehicle, Vehicle) or calibration is not None:
        veh = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle or default_vehicle_dir())
        return _finish(_build(veh, calibration), soc0, dt)
    from hevval.sim.cache import setup_path

    d = Path(vehicle or default_vehicle_dir())
    cached = setup_path(d) if d.is_dir() else None
    if cached is not None and cached.exists():
        try:
            z = np.load(cached, allow_pickle=False)
            base = SimSetup(str(z["name"]), float(z["fuel_density"]), float(z["fuel_lhv"]), z["P"],
                            tuple(np.ascontiguousarray(z[f"a{i}"]) for i in range(int(z["n_arrays"]))), 0.0)
            return _finish(base, soc0, dt)
        except (OSError, KeyError, ValueError):
            pass  # a damaged cache entry is rebuilt below
    base = _build(load_vehicle(d))
    if cached is not None:
        try:
            from hevval.core.atomic import atomic_path

            cached.parent.mkdir(parents=True, exist_ok=True)
            with atomic_path(cached) as tmp:
                with open(tmp, "wb") as f:
                    np.savez(f, name=base.name, fuel_density=base.fuel_density, fuel_lhv=base.fuel_lhv, P=base.P,
                             n_arrays=len(base.arrays), **{f"a{i}": a for i, a in enumerate(base.arrays)})
        except OSError:
            pass  # a read-only home: simply no cache
    return _finish(base, soc0, dt)


def _finish(base: SimSetup, soc0: float, dt: float) -> SimSetup:
    """Apply and check the run options (initial SOC, step) on a vehicle's setup."""
    P = base.P
    if not (P[L.P_SOC_MIN] <= soc0 <= P[L.P_SOC_MAX]):
        raise HevvalInputError(None, f"--soc0 {soc0} outside the battery's window [{P[L.P_SOC_MIN]}, {P[L.P_SOC_MAX]}]")
    # The lags (5), (12) are discretised exactly, but the clutch lock test and the PI loops
    # around them assume they are resolved: a step above half the fastest time constant is refused.
    stable = 0.5 * min(P[L.P_TAU_C], P[L.P_TAU_M], P[L.P_THR_TAU])
    if not (dt > 0) or dt > stable + 1e-12:
        raise HevvalInputError(None, f"step dt = {dt} s is unstable for the clutch/motor/throttle time constants "
                                     f"(actuator {P[L.P_TAU_C]:g} s, motor {P[L.P_TAU_M]:g} s, "
                                     f"throttle {P[L.P_THR_TAU]:g} s): use dt <= {stable:g} s")
    # the engine transport delay in whole steps, as hevval.sim.engine_delay.delay_steps rounds it
    n_delay = math.floor(P[L.P_ENG_DELAY] / dt + 0.5) if dt > 0 else 0
    if n_delay > L.ENG_DELAY_MAX_STEPS:
        raise HevvalInputError(None, f"[plant] 'engine_transport_delay_s' = {P[L.P_ENG_DELAY]:g} s is "
                                     f"{n_delay} steps of {dt:g} s: at most {L.ENG_DELAY_MAX_STEPS}")
    st = base.with_params(dt=dt, soc0=soc0)
    if P[L.P_SOC_REF_GIVEN] == 0.0:
        st = st.with_params(soc_ref=soc0)
    return replace(st, stable_dt=stable)


def _rc_battery(veh: Vehicle, b) -> tuple[dict, dict]:
    """The RC battery of ``[battery] model`` (:mod:`hevval.sim.battery_rc`): its parameters (the
    branches' time constants, 1 s and unused for a branch the model lacks; hysteresis H [V] and
    rate kappa [1/C]) and its tables (zero resistances for a branch the model lacks)."""
    from hevval.models.battery import branches_of

    rc = branches_of(veh)
    taus = (tuple(rc.tau) if rc is not None else ()) + (1.0, 1.0)
    vals = dict(n_branches=0 if rc is None else len(rc.tau), tau1=taus[0], tau2=taus[1],
                hyst_v=_num(veh, "battery", "hysteresis_V", 0.0, 0.05 * float(np.max(b.ocv))),
                hyst_rate=_num(veh, "battery", "hysteresis_rate_per_C", 0.0, 1.0))
    soc = np.array([0.0, 1.0]) if rc is None else rc.soc
    tables = {"rc_soc": soc}
    for k in (1, 2):
        have = rc is not None and len(rc.tau) >= k
        for s, col in (("c", "charge"), ("d", "discharge")):
            r = getattr(rc, "r_" + col)[k - 1] if have else np.zeros(soc.size)
            if have and not np.all(r > 0):
                raise HevvalInputError(veh.path, f"[battery] rc_table: r{k}_{col}_ohm must be positive "
                                                 "for the simulator")
            tables[f"rc_r{k}{s}"] = r
    return vals, tables


def _build(veh: Vehicle, calibration: Vehicle | None = None) -> SimSetup:
    """Read the simulator's parameters of ``veh`` (its [plant], [driver], [hcu], [shift], [ecms] sections)."""
    from hevval.sim.hcu.ecms import build_tables, load_tables

    veh.require_simulator()
    soc0, dt = 0.6, 0.01  # placeholders, set by _finish
    e, m, b, c, a, body = veh.engine, veh.motor, veh.battery, veh.clutch, veh.amt, veh.body
    thr_tau = _num(veh, "plant", "throttle_time_constant_s", 1e-4)
    kiss = float(c.torque_curve.x[np.argmax(c.torque_curve.y > 0)] - 1e-9) if np.any(c.torque_curve.y > 0) else 0.0
    kiss = max(kiss - 0.03, 0.0)  # a little short of touching: no torque before phase B
    vals = dict(
        dt=dt, soc0=soc0, ems_strategy=_strategy(veh), mu_star=_num(veh, "ecms", "mu0", 0.1, 20.0), mu_adapt=1.0,
        mass=body.mass, wheel_radius=body.wheel_radius, wheel_inertia=body.wheel_inertia,
        rl_a=body.road_load_a, rl_b=body.road_load_b, rl_c=body.road_load_c,
        i0=body.final_drive_ratio, eta0=body.final_drive_efficiency,
        j_e=e.inertia, w_idle=e.idle_speed, w_emax=e.max_speed, lhv=e.fuel_lhv, thr_tau=thr_tau,
        idle_kp=_num(veh, "plant", "idle_kp_Nm_per_radps", 0.0),
        idle_ki=_num(veh, "plant", "idle_ki_Nm_per_rad", 0.0),
        spd_kp=_num(veh, "plant", "speed_kp_Nm_per_radps", 0.0),
        spd_ki=_num(veh, "plant", "speed_ki_Nm_per_rad", 0.0),
        j_m=m.inertia, tau_m=m.time_constant,
        capacity=b.capacity, eta_c=b.coulombic_efficiency, soc_min=b.soc_min, soc_max=b.soc_max,
        v_min=b.voltage_min, v_max=b.voltage_max, p_aux=b.aux_power,
        tau_c=c.actuator_time_constant, gamma=c.static_friction_factor, w_lock=c.lock_speed_threshold,
        x_max=c.position_max, x_kiss=kiss,
        j_in=a.input_inertia, t_dis=a.disengage_torque_threshold, w_sync=a.sync_speed_window,
        t_speedtest=a.min_speed_testing_time, n_gears=a.n_gears,
        brake_max=_num(veh, "plant", "brake_max_torque_Nm", 1.0),
        drv_kp=_num(veh, "driver", "kp_per_s", 0.0), drv_ki=_num(veh, "driver", "ki_per_s2", 0.0),
        preview=_num(veh, "driver", "preview_s", 0.0, 5.0),
        smoothing=_num(veh, "driver", "smoothing_s", 0.0, 10.0),
        soft_stop_v=_num(veh, "driver", "soft_stop_kmh", 0.1, 30.0) / 3.6,
        soft_stop_a=_num(veh, "driver", "soft_stop_decel_mps2", 0.05, 5.0),
        regen_pedal=_num(veh, "driver", "regen_pedal_threshold", 0.0, 0.5),
        follow_err=_num(veh, "driver", "follow_error_kmh", 0.5),
        follow_time=_num(veh, "driver", "follow_time_s", 0.1),
        soc_ref=_soc_ref(veh, soc0),
        mu_kp=_num(veh, "hcu", "mu_kp", 0.0), mu_ki=_num(veh, "hcu", "mu_ki", 0.0),
        mu_min=_num(veh, "ecms", "mu_min", 0.0), mu_max=_num(veh, "ecms", "mu_max", 0.0),
        coast_regen=_num(veh, "hcu", "coast_regen_torque_Nm", 0.0),
        mode_dwell=_num(veh, "hcu", "mode_dwell_s", 0.0),
        dem_hyst=_num(veh, "hcu", "demand_hysteresis", 0.0, 0.9),
        ramp_down=_num(veh, "hcu", "ramp_down_time_s", 0.01), sync_time=_num(veh, "hcu", "sync_time_s", 0.01),
        ramp_up=_num(veh, "hcu", "ramp_up_time_s", 0.01),
        upshift_clutch_open=_flag(veh, "hcu", "upshift_clutch_open"),
        sync_kp=_num(veh, "hcu", "sync_kp_Nm_per_radps", 0.0),
        cl_rate=_num(veh, "hcu", "clutch_torque_rate_Nm_per_s", 1.0),
        cl_window=_num(veh, "hcu", "clutch_phase_a_window_rpm", 1.0) * RPM,
        cl_ramp=_num(veh, "hcu", "clutch_ramp_time_s", 0.01),
        slip_tau=_num(veh, "hcu", "slip_time_constant_s", 0.01),
        jerk_max=_num(veh, "hcu", "comfort_jerk_mps3", 0.0),
        accel_max=_num(veh, "hcu", "max_acceleration_mps2", 0.0),
        shift_interval=_num(veh, "shift", "min_interval_s", 0.0),
        drv_compliant=_driveline_model(veh),
        shaft_k=_num(veh, "driveline", "shaft_stiffness_Nm_per_rad", 1.0),
        shaft_c=_num(veh, "driveline", "shaft_damping_Nms_per_rad", 0.0),
        shaft_beta=_num(veh, "driveline", "backlash_rad", 0.0, 0.5),
        v_standstill=_num(veh, "shift", "standstill_kmh", 0.0) / 3.6,
        # true-plant variants (issue 12 item 7): engine transport delay, clutch friction vs slip and temperature
        eng_delay=_num(veh, "plant", "engine_transport_delay_s", 0.0, L.ENG_DELAY_MAX_S),
        cl_slip_gain=_num(veh, "clutch", "friction_slip_gain", -0.5, 1.0),
        cl_slip_sat=_num(veh, "clutch", "friction_slip_saturation_rpm", 1.0, 5000.0) * RPM,
        cl_fade=_num(veh, "clutch", "friction_fade_per_K", 0.0, 0.05),
        cl_fade_onset=_num(veh, "clutch", "fade_onset_degC", -50.0, 1000.0),
        cl_th_cap=_num(veh, "clutch", "thermal_capacity_J_per_K", 1.0),
        cl_th_res=_num(veh, "clutch", "thermal_resistance_K_per_W", 1e-6),
        cl_t_amb=_num(veh, "clutch", "ambient_degC", -60.0, 200.0),
    )
    rc_vals, rc_tables = _rc_battery(veh, b)
    vals.update(rc_vals)
    # the soc reference of the mu PI follows the initial SOC (charge sustaining) unless set
    vals["soc_ref_given"] = 1.0 if "soc_ref" in _sec(veh, "hcu") else 0.0
    P = np.array([float(vals[n]) for n in L.PARAMS])
    sh_p = _lines(veh, "shift", "pedal")
    sh_up = _lines(veh, "shift", "upshift_rpm") * RPM
    sh_dn = _lines(veh, "shift", "downshift_rpm") * RPM
    if not (sh_p.size == sh_up.size == sh_dn.size >= 2) or np.any(np.diff(sh_p) <= 0) or np.any(sh_dn >= sh_up):
        raise HevvalInputError(veh.path, "[shift] lines need equal lengths >= 2, increasing pedal, downshift below upshift")
    cal = calibration or veh
    tab = load_tables(cal)
    # tables made from other maps would split the torque for another powertrain: refuse them
    fresh = build_tables(cal, tab.mu[0], tab.mu[-1], float(np.round(tab.mu[1] - tab.mu[0], 10)))
    if (fresh.w.shape != tab.w.shape or fresh.mu.shape != tab.mu.shape
            or not np.allclose(fresh.t_dem_ev, tab.t_dem_ev, rtol=1e-4, atol=1e-2)
            or not np.allclose(fresh.t_m_hev, tab.t_m_hev, rtol=1e-4, atol=1e-2)):
        from hevval.sim.hcu.ecms import tables_path

        raise HevvalInputError(tables_path(cal), "the ECMS tables do not match the engine and motor maps "
                                                 "(run `hevval ecms-tables --vehicle DIR` after changing a map)")
    fl = e.full_load
    tables = dict(fl_x=fl.x, fl_max=fl.y, fl_mot=e.motoring.y,
                  fm_x=e.fuel_map.x, fm_y=e.fuel_map.y, fm_z=e.fuel_map.z,
                  ml_x=m.max_torque.x, ml_max=m.max_torque.y, ml_min=m.min_torque.y,
                  mp_x=m.power_map.x, mp_y=m.power_map.y, mp_z=m.power_map.z,
                  b_soc=b.soc, b_ocv=b.ocv, b_rd=b.r_discharge, b_rc=b.r_charge,
                  c_x=c.torque_curve.x, c_t=c.torque_curve.y, ratios=a.ratios, effs=a.efficiencies,
                  e_mu=tab.mu, e_w=tab.w, e_tdem=tab.t_dem_ev, e_tmh=tab.t_m_hev, sh_p=sh_p, sh_up=sh_up, sh_dn=sh_dn,
                  **rc_tables)
    # the loop's order (layout.TABLES); writeable contiguous copies: one compiled signature
    # whatever the loader returned
    arrays = tuple(np.array(tables[n], dtype=np.float64, order="C", copy=True) for n in L.TABLE_NAMES)
    if not np.array_equal(e.motoring.x, fl.x):
        raise HevvalInputError(veh.path, "engine motoring and full-load curves must share their speed axis")
    return SimSetup(veh.name, veh.engine.fuel_density, veh.engine.fuel_lhv, P, arrays, 0.0)


# -- results -----------------------------------------------------------------------------

@dataclass
class Summary:
    """What ``--summary`` prints; energies in J, fuel in L/100 km."""

    cycle: str
    duration_s: float
    distance_km: float
    mu_star: float
    mu_adapted: bool
    fuel_kg: float
    fuel_l_per_100km: float
    fuel_l_per_100km_soc_corrected: float
    soc0: float
    soc_final: float
    n_shifts: int
    n_engagements: int
    n_launches: int
    mean_shift_s: float
    mean_sync_s: float
    mean_engagement_s: float
    mean_launch_s: float
    rms_error_kmh: float
    max_error_kmh: float
    rms_error_all_kmh: float
    max_error_all_kmh: float
    energy: dict = field(default_factory=dict)
    balance_residual_J: float = 0.0
    balance_relative: float = 0.0

    def lines(self) -> list[str]:
        return [
            f"cycle               {self.cycle}: {self.duration_s:.0f} s, {self.distance_km:.3f} km",
            f"equivalence factor  mu* = {self.mu_star:.4f}" + (" (online PI (31) on)" if self.mu_adapted else ""),
            f"fuel                {self.fuel_l_per_100km:.2f} L/100 km ({self.fuel_kg:.3f} kg); "
            f"SOC-corrected {self.fuel_l_per_100km_soc_corrected:.2f} L/100 km",
            f"SOC                 {self.soc0:.4f} -> {self.soc_final:.4f} ({self.soc_final - self.soc0:+.4f})",
            f"gear shifts         {self.n_shifts} (mean {self.mean_shift_s:.2f} s, synchronisation {self.mean_sync_s:.2f} s)",
            f"clutch engagements  {self.n_engagements} (mean {self.mean_engagement_s:.2f} s; "
            f"{self.n_launches} launches, mean {self.mean_launch_s:.2f} s)",
            f"speed tracking      RMS {self.rms_error_kmh:.3f} km/h, max {self.max_error_kmh:.3f} km/h outside shifts "
            f"(all samples: RMS {self.rms_error_all_kmh:.3f}, max {self.max_error_all_kmh:.3f})",
            f"energy balance      residual {self.balance_residual_J / 1e3:.3f} kJ ({100 * self.balance_relative:.4f} % of inputs)",
        ]


@dataclass
class SimResult:
    run: object  # hevval.core.run.Run
    summary: Summary
    stats: np.ndarray


def energy_balance(S: np.ndarray) -> tuple[dict, float, float]:
    """The energy flows of a run and the residual of

        E_fuel - dE_batt,chem (+ RC switch) = engine loss + clutch + motor/inverter + battery ohmic + coulombic
                                + gearbox + final drive + synchroniser + brake + road load + aux + dE_kin
                                + dE_shaft + shaft damper + shaft numerical   (compliant driveline, hevval/sim/shaft.py)
                                + RC-branch losses + energy in the branch capacitors + hysteresis

    (all in J).  Returns (flows, residual, residual / (E_fuel + |dE_batt,chem|))."""
    g = {n: float(S[i]) for i, n in enumerate(L.STATS) if n.startswith(("e_", "ke"))}
    flows = {
        "fuel_chemical": g["e_fuel"],
        "battery_chemical_out": -g["e_batt_chem"],
        "engine_loss": g["e_fuel"] - g["e_engine_shaft"],
        "clutch_slip_loss": g["e_clutch_loss"],
        "motor_inverter_loss": g["e_motor_el"] - g["e_motor_mech"],
        "battery_ohmic_loss": g["e_batt_ohmic"],
        "battery_coulombic_loss": g["e_batt_coulombic"],
        "gearbox_loss": g["e_gear_loss"],
        "final_drive_loss": g["e_fd_loss"],
        "synchroniser_loss": g["e_sync_loss"],
        "brake": g["e_brake"],
        "road_load": g["e_road"],
        "auxiliaries": g["e_aux"],
        "battery_rc_loss": g["e_batt_rc_loss"],
        "battery_rc_storage": g["e_batt_rc_store"],
        # what the changes of the branches' C_k = tau_k / R_k(SOC, sign I) put into their capacitors
        "battery_rc_switch": g["e_batt_rc_switch"],
        "battery_hysteresis": g["e_batt_hyst"],
        "kinetic_change": g["ke1"] - g["ke0"],
        "shaft_potential_change": g["e_shaft_pe"],
        "shaft_damper_loss": g["e_shaft_damp"],
        "shaft_numerical_loss": g["e_shaft_num"],
        "wheel_work": g["e_wheel"],
        # the terminal power that the motor did not draw (zero unless the pack clipped a demand)
        "bus_mismatch": -g["e_batt_terminal"] - g["e_motor_el"] - g["e_aux"],
    }
    sinks = sum(flows[k] for k in ("engine_loss", "clutch_slip_loss", "motor_inverter_loss", "battery_ohmic_loss",
                                   "battery_coulombic_loss", "gearbox_loss", "final_drive_loss", "synchroniser_loss",
                                   "brake", "road_load", "auxiliaries", "kinetic_change", "bus_mismatch",
                                   "shaft_potential_change", "shaft_damper_loss", "shaft_numerical_loss",
                                   "battery_rc_loss", "battery_rc_storage", "battery_hysteresis"))
    sources = flows["fuel_chemical"] + flows["battery_chemical_out"] + flows["battery_rc_switch"]
    res = sources - sinks
    return flows, res, res / max(flows["fuel_chemical"] + abs(flows["battery_chemical_out"]), 1.0)


def loop_function(threads: bool = False):
    """The compiled step loop: the ahead-of-time module (:mod:`hevval.sim.aot`) where it
    can be had, which spares a fresh process numba's start-up, else numba's JIT; the JIT
    always for ``threads`` (it releases the GIL, the ahead-of-time module does not)."""
    if not threads:
        from hevval.sim import aot

        fn = aot.run_loop()
        if fn is not None:
            return fn
    from hevval.sim.loop import run_loop

    return run_loop


def _run_compiled(st: SimSetup, cyc: Cycle, decim: int, record: bool = True, threads: bool = False):
    from hevval.sim.reference import reference

    run_loop = loop_function(threads)

    dt = st.P[L.P_DT]
    n = int(round(cyc.duration / dt)) + 1
    rows = (n - 1) // decim + 1 if record else 1
    rec = np.empty((rows, L.N_RECORD))
    S = np.zeros(L.N_STATS)
    cyc_v, ref_v, ref_a = reference(cyc.t, cyc.v, dt, n, float(st.P[L.P_PREVIEW]), float(st.P[L.P_SMOOTHING]))
    got = run_loop(st.P, *st.arrays, cyc_v, ref_v, ref_a, n, decim if record else n + 1, rec, S)
    return rec[:got], S


def _summary(cyc: Cycle, st: SimSetup, S: np.ndarray, mu_star: float) -> Summary:
    P = st.P
    dist_km = S[L.S_DISTANCE_M] / 1000.0
    litres = S[L.S_FUEL_KG] / st.fuel_density * 1000.0
    # SOC correction: the change of stored electric energy valued with the run's own
    # equivalence factor (the ECMS price of electric energy in fuel power): energy left in the
    # pack was paid for with fuel, energy taken from it would have to be
    d_chem = S[L.S_E_BATT_CHEM]  # [J], + stored
    corr_kg = -mu_star * d_chem / st.fuel_lhv
    litres_c = (S[L.S_FUEL_KG] + corr_kg) / st.fuel_density * 1000.0
    flows, res, rel = energy_balance(S)
    n_err = max(S[L.S_ERR_N], 1.0)
    n_all = max(S[L.S_STEPS_DONE], 1.0)
    ns, ne, nl = int(S[L.S_N_SHIFTS]), int(S[L.S_N_ENGAGEMENTS]), int(S[L.S_N_LAUNCHES])
    return Summary(
        cycle=cyc.name, duration_s=cyc.duration, distance_km=dist_km, mu_star=mu_star,
        mu_adapted=bool(P[L.P_MU_ADAPT] > 0), fuel_kg=float(S[L.S_FUEL_KG]),
        fuel_l_per_100km=litres / max(dist_km, 1e-9) * 100.0,
        fuel_l_per_100km_soc_corrected=litres_c / max(dist_km, 1e-9) * 100.0,
        soc0=float(P[L.P_SOC0]), soc_final=float(S[L.S_SOC_FINAL]),
        n_shifts=ns, n_engagements=ne, n_launches=nl,
        mean_shift_s=S[L.S_SHIFT_TIME_SUM] / max(ns, 1), mean_sync_s=S[L.S_SYNC_TIME_SUM] / max(ns, 1),
        mean_engagement_s=S[L.S_ENGAGE_TIME_SUM] / max(ne, 1), mean_launch_s=S[L.S_LAUNCH_TIME_SUM] / max(nl, 1),
        rms_error_kmh=math.sqrt(S[L.S_ERR_SQ_SUM] / n_err), max_error_kmh=float(S[L.S_ERR_MAX]),
        rms_error_all_kmh=math.sqrt(S[L.S_ERR_SQ_SUM_ALL] / n_all), max_error_all_kmh=float(S[L.S_ERR_MAX_ALL]),
        energy=flows, balance_residual_J=res, balance_relative=rel,
    )


def _check_follow(cyc: Cycle, S: np.ndarray) -> None:
    if S[L.S_STATUS] != 0:
        raise HevvalInputError(cyc.source, f"the vehicle cannot follow the cycle: at t = {S[L.S_FAIL_T]:.1f} s it runs "
                                           f"{S[L.S_FAIL_V] * 3.6:.1f} km/h against {S[L.S_FAIL_VREF] * 3.6:.1f} km/h "
                                           f"({(S[L.S_FAIL_VREF] - S[L.S_FAIL_V]) * 3.6:.1f} km/h behind)")


def find_mu(cyc: Cycle, st: SimSetup, tol: float = SOC_TOLERANCE, lo: float | None = None,
            hi: float | None = None, max_iter: int = 24) -> tuple[float, np.ndarray]:
    """mu* of ``cyc`` by the middle-point method: bisect on mu* until the final SOC (with the
    PI adaptation (31) on) is within ``tol`` of the initial SOC.  A larger mu makes electric
    energy dearer, so the final SOC grows with mu*.  Returns (mu*, stats of that run); if the
    bracket collapses without reaching ``tol`` the run closest to charge-sustaining is returned."""
    soc0 = st.P[L.P_SOC0]
    lo = st.P[L.P_MU_MIN] if lo is None else lo
    hi = st.P[L.P_MU_MAX] if hi is None else hi
    best = None

    def final(mu):
        nonlocal best
        _, S = _run_compiled(st.with_params(mu_star=mu), cyc, 1, record=False)
        _check_follow(cyc, S)
        d = S[L.S_SOC_FINAL] - soc0
        if best is None or abs(d) < abs(best[1]):
            best = (mu, d, S)
        return d

    d_lo, d_hi = final(lo), final(hi)
    if d_lo > 0 or d_hi < 0:
        return best[0], best[2]
    for _ in range(max_iter):
        # aim at half the tolerance: the final SOC is only piecewise continuous in mu* (the
        # split is bang-bang), so the margin keeps a neighbouring jump from mattering
        if abs(best[1]) <= 0.5 * tol:
            break
        mid = 0.5 * (lo + hi)
        d = final(mid)
        if d > 0:
            hi = mid
        else:
            lo = mid
        if hi - lo < 1e-4:
            break
    return best[0], best[2]


def simulate(cycle: Cycle | str, vehicle: Vehicle | str | None = None, soc0: float = 0.6,
             mu: float | str | None = None, dt: float = 0.01, rate: float | None = None,
             adapt: bool = True, record: bool = True, strategy: str | None = None) -> SimResult:
    """Simulate ``cycle`` (a :class:`Cycle` or a name/path) with ``vehicle`` (a :class:`Vehicle`,
    a directory, a :class:`SimSetup` already made by :func:`setup`, or None for the reference bus).

    ``mu``: a float mu*, ``"auto"`` (bisection for charge sustaining) or None (``[ecms] mu0``).
    ``rate``: output rate [Hz], default 1/dt (every step); must divide the step rate.
    ``strategy``: the energy-management strategy by name (:data:`hevval.sim.hcu.registry.STRATEGIES`),
    default the vehicle's ``[ems] strategy``.
    Bad input raises :class:`HevvalInputError` before anything is written.
    """
    from hevval.core.run import Run, RunMeta

    cyc = cycle if isinstance(cycle, Cycle) else load_cycle(cycle)
    st = _finish(vehicle, soc0, dt) if isinstance(vehicle, SimSetup) else setup(vehicle, soc0=soc0, dt=dt)
    if not adapt:
        st = st.with_params(mu_adapt=0.0)
    if strategy is not None:
        from hevval.sim.hcu.registry import strategy_id

        st = st.with_params(ems_strategy=strategy_id(strategy))
    rate = 1.0 / dt if rate is None else float(rate)
    decim = (1.0 / dt) / rate if rate > 0 else 0
    if not rate > 0 or abs(decim - round(decim)) > 1e-6 or round(decim) < 1:
        raise HevvalInputError(None, f"--rate {rate} Hz must divide the step rate {1.0 / dt:g} Hz")
    decim = int(round(decim))
    if isinstance(mu, str):
        if mu.lower() != "auto":
            try:
                mu = float(mu)
            except ValueError:
                raise HevvalInputError(None, f"--mu must be 'auto' or a number, got {mu!r}") from None
    if mu is None:
        mu_star = float(st.P[L.P_MU_STAR])
    elif isinstance(mu, str):
        mu_star, _ = find_mu(cyc, st)
    else:
        mu_star = float(mu)
        if not (st.P[L.P_MU_MIN] <= mu_star <= st.P[L.P_MU_MAX]):
            raise HevvalInputError(None, f"--mu {mu_star} outside the table range "
                                         f"[{st.P[L.P_MU_MIN]}, {st.P[L.P_MU_MAX]}]")
    st = st.with_params(mu_star=mu_star)
    rec, S = _run_compiled(st, cyc, decim, record=record)
    _check_follow(cyc, S)
    summary = _summary(cyc, st, S, mu_star)
    run = None
    if record:
        t = np.arange(rec.shape[0]) * dt * decim
        data = {name: rec[:, i] for i, name in enumerate(L.RECORD)}
        from hevval.sim.hcu.registry import strategy_name

        meta = RunMeta(source=None, extra={"format": "simulation", "cycle": cyc.name, "vehicle": st.name,
                                           "strategy": strategy_name(st.P[L.P_EMS_STRATEGY]), "dt": dt, "mu_star": mu_star, "soc0": soc0})
        run = Run.from_arrays(t, data, meta=meta)
    return SimResult(run=run, summary=summary, stats=S)
