"""The vehicle directory: ``vehicle.toml`` plus CSV maps, loaded into typed,
checked parameters in SI units.

Keys in ``vehicle.toml`` carry their unit in the name (``idle_speed_rpm``,
``inertia_kgm2``) so the file reads on its own; :func:`load_vehicle` converts
everything to SI.  Map CSVs are long-format tables (one row per grid point);
2-D maps must fill their grid completely.  Every problem is reported as a
:class:`~hevval.core.errors.HevvalInputError` naming the file and the key or column.
Sections the models do not know (``[hcu]``, ``[driver]``, ...) are kept in
:attr:`Vehicle.raw` for the simulator.  A table or key that no part of hevval
reads (``[bdy]``, ``road_load_a_N``) is refused naming the nearest valid one
(:func:`vehicle_spec`): a typo would otherwise leave a default in its place.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hevval.core.errors import HevvalInputError, read_toml
from hevval.models.maps import Curve, Map2D

RPM = 2.0 * math.pi / 60.0
G = 9.80665  # standard gravity [m/s^2]


@dataclass(frozen=True)
class EngineParams:
    full_load: Curve  # max torque [N m] vs speed [rad/s]
    motoring: Curve  # closed-throttle (friction) torque [N m, <= 0] vs speed [rad/s]
    fuel_map: Map2D  # fuel rate [kg/s] on speed [rad/s] x torque [N m]
    inertia: float  # [kg m^2]
    idle_speed: float | None  # [rad/s]; simulator only
    max_speed: float | None  # [rad/s]; simulator only
    fuel_lhv: float  # lower heating value [J/kg]
    fuel_density: float  # [kg/m^3]


@dataclass(frozen=True)
class MotorParams:
    max_torque: Curve | None  # [N m] vs speed [rad/s], >= 0; simulator only
    min_torque: Curve | None  # [N m] vs speed [rad/s], <= 0 (regeneration limit); simulator only
    power_map: Map2D  # electric power [W] on speed [rad/s] x torque [N m]; > 0 drawn from the bus
    inertia: float  # [kg m^2]
    time_constant: float  # torque response [s]


@dataclass(frozen=True)
class BatteryParams:
    soc: np.ndarray  # axis [-]
    ocv: np.ndarray  # open-circuit voltage [V]
    r_discharge: np.ndarray  # [ohm]
    r_charge: np.ndarray  # [ohm]
    capacity: float  # [C] (A s)
    coulombic_efficiency: float  # applied to charging current [-]
    soc_min: float | None  # simulator only (HCU limits)
    soc_max: float | None
    voltage_min: float | None  # [V]; simulator only
    voltage_max: float | None  # [V]; simulator only
    aux_power: float  # electrical auxiliaries on the battery bus [W], drawn


@dataclass(frozen=True)
class ClutchParams:
    torque_curve: Curve  # transmissible torque [N m] vs actuator position [rad]
    position_max: float  # fully closed [rad]; 0 is fully open
    actuator_time_constant: float | None  # [s], eq. (12); simulator only
    static_friction_factor: float  # gamma > 1: static / kinetic capacity
    lock_speed_threshold: float | None  # slip speed below which the clutch may lock [rad/s]; simulator only


@dataclass(frozen=True)
class AmtParams:
    ratios: np.ndarray  # i_g per gear 1..N
    efficiencies: np.ndarray  # per gear, 0..1
    input_inertia: float  # input shaft incl. clutch driven plate [kg m^2]
    disengage_torque_threshold: float | None  # |T| below which a gear may be pulled out [N m]; simulator only
    sync_speed_window: float | None  # speed error accepted for engagement [rad/s]; simulator only
    min_speed_testing_time: float | None  # [s]; simulator only

    @property
    def n_gears(self) -> int:
        return int(self.ratios.size)


@dataclass(frozen=True)
class BodyParams:
    mass: float  # [kg]
    wheel_radius: float  # [m]
    wheel_inertia: float  # all wheels [kg m^2]
    road_load_a: float  # [N]
    road_load_b: float  # [N/(m/s)]
    road_load_c: float  # [N/(m/s)^2]
    final_drive_ratio: float
    final_drive_efficiency: float


#: the sections of ``vehicle.toml`` that hold subsystem parameters
SECTIONS = ("engine", "motor", "battery", "clutch", "amt", "body")

#: keys only the simulator needs (``hevval simulate``); ``validate`` runs without them
SIMULATOR_ONLY = {
    "engine": ("idle_speed_rpm", "max_speed_rpm"),
    "motor": ("torque_limits",),
    "battery": ("soc_min", "soc_max", "voltage_min_V", "voltage_max_V"),
    "clutch": ("actuator_time_constant_s", "lock_speed_threshold_rpm"),
    "amt": ("disengage_torque_threshold_Nm", "sync_speed_window_rpm", "min_speed_testing_time_s"),
    "body": (),
}


@dataclass(frozen=True)
class Vehicle:
    """A vehicle directory's parameters; a section absent from ``vehicle.toml`` is None
    (a partial vehicle: only the checks that need what is there can run)."""

    name: str
    path: str | None
    engine: EngineParams | None
    motor: MotorParams | None
    battery: BatteryParams | None
    clutch: ClutchParams | None
    amt: AmtParams | None
    body: BodyParams | None
    raw: dict = field(default_factory=dict)
    #: the RC branches of an in-memory vehicle (:class:`hevval.models.battery.RcBranches`), in
    #: place of ``[battery] rc_table``; None: :func:`hevval.models.battery.branches_of` reads ``raw``
    rc: object | None = None

    def missing(self, sections) -> list[str]:
        """Those of ``sections`` (names of :data:`SECTIONS`) this vehicle does not have."""
        return [s for s in sections if getattr(self, s) is None]

    def require_simulator(self) -> None:
        """Raise :class:`HevvalInputError` naming the file and every section or key the
        simulator needs that this vehicle lacks (:data:`SIMULATOR_ONLY`)."""
        absent = [f"[{s}]" for s in self.missing(SECTIONS)]
        absent += [f"[{s}] {k}" for s, keys in SIMULATOR_ONLY.items() if getattr(self, s) is not None
                   for k in keys if k not in self.raw.get(s, {})]
        if absent:
            raise HevvalInputError(self.path, "the simulator needs " + ", ".join(absent)
                                   + " (a partial vehicle can only be validated)")


#: keys the subsystem loaders below read (the simulator's own keys come from the reference file)
SECTION_KEYS = {
    "engine": ("full_load", "fuel_map", "inertia_kgm2", "idle_speed_rpm", "max_speed_rpm", "fuel_lhv_MJ_per_kg",
               "fuel_density_kg_per_m3"),
    "motor": ("torque_limits", "power_map", "inertia_kgm2", "time_constant_s"),
    "battery": ("table", "capacity_Ah", "coulombic_efficiency", "soc_min", "soc_max", "voltage_min_V",
                "voltage_max_V", "aux_power_W", "model", "rc_table", "tau1_s", "tau2_s"),
    "clutch": ("torque_curve", "actuator_time_constant_s", "static_friction_factor", "lock_speed_threshold_rpm"),
    "amt": ("ratios", "efficiencies", "input_inertia_kgm2", "disengage_torque_threshold_Nm", "sync_speed_window_rpm",
            "min_speed_testing_time_s"),
    "body": ("mass_kg", "wheel_radius_m", "wheel_inertia_kgm2", "road_load_A_N", "road_load_B_N_per_mps",
             "road_load_C_N_per_mps2", "final_drive_ratio", "final_drive_efficiency"),
}
#: optional keys read by other parts of hevval that the reference bus does not set
OPTIONAL_KEYS = {
    "hcu": ("soc_ref",),  # hevval.sim.simulate: the charge-sustaining target of (31)
    "fuel_meter": ("time_constant_s", "dead_time_s"),  # hevval identify fuel-meter, the fuel_rate check
    # hevval identify roadload from battery power (a BEV without torque channels)
    "electric_drive": ("mass_kg", "road_load_A_N", "road_load_B_N_per_mps", "road_load_C_N_per_mps2",
                       "drive_efficiency", "regen_efficiency", "aux_power_W"),
}


def vehicle_spec() -> dict:
    """Every table and key a ``vehicle.toml`` may hold, for :func:`hevval.core.schema.check_keys`:
    the subsystem keys (:data:`SECTION_KEYS`), every key of the reference bus's file (the
    simulator's one source of defaults, so it lists every key the simulator reads:
    ``tests/test_sim_defaults.py``), :data:`OPTIONAL_KEYS` and ``[provenance.*]`` (written by
    ``hevval identify``)."""
    from hevval.core.schema import ANY

    spec: dict = {"name": None, "description": None, "provenance": {ANY: {ANY: None}}}
    for sec, keys in list(SECTION_KEYS.items()) + list(OPTIONAL_KEYS.items()):
        spec.setdefault(sec, {}).update(dict.fromkeys(keys))
    for sec, table in _reference_doc().items():
        if isinstance(table, dict):
            spec.setdefault(sec, {}).update(dict.fromkeys(table))
    return spec


def _reference_doc() -> dict:
    return _read_reference(str(default_vehicle_dir() / "vehicle.toml"))


@functools.lru_cache(maxsize=2)
def _read_reference(path: str) -> dict:
    import tomllib

    with open(path, "rb") as f:
        return tomllib.load(f)


# -- reading helpers -------------------------------------------------------------------

class _Section:
    """Typed access to one TOML table, with errors naming file and key."""

    def __init__(self, doc: dict, name: str, path: Path):
        self.name, self.path = name, path
        table = doc.get(name)
        if not isinstance(table, dict):
            raise HevvalInputError(path, f"missing section [{name}]")
        self.t = table

    def num(self, key: str, lo: float | None = None, hi: float | None = None, default=None) -> float | None:
        if key not in self.t:
            if default is not None:
                return float(default)
            if key in SIMULATOR_ONLY.get(self.name, ()):
                return None  # required only by the simulator (Vehicle.require_simulator)
            raise HevvalInputError(self.path, f"[{self.name}] missing '{key}'")
        v = self.t[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise HevvalInputError(self.path, f"[{self.name}] '{key}' must be a number, got {v!r}")
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise HevvalInputError(self.path, f"[{self.name}] '{key}' = {v} outside [{lo}, {hi}]")
        return float(v)

    def positive(self, key: str, default=None) -> float | None:
        v = self.num(key, default=default)
        if v is not None and v <= 0:
            raise HevvalInputError(self.path, f"[{self.name}] '{key}' must be positive, got {v}")
        return v

    def array(self, key: str) -> np.ndarray:
        v = self.t.get(key)
        if not isinstance(v, list) or not v or not all(isinstance(x, (int, float)) for x in v):
            raise HevvalInputError(self.path, f"[{self.name}] '{key}' must be a list of numbers")
        return np.asarray(v, dtype=float)

    def table(self, key: str, columns: list[str]) -> tuple[Path, dict[str, np.ndarray]]:
        from hevval.core.schema import data_file, inside

        name = self.t.get(key)
        if not isinstance(name, str):
            raise HevvalInputError(self.path, f"[{self.name}] '{key}' must name a CSV file")
        csv = inside(self.path, name, f"[{self.name}] {key}")  # in the vehicle's folder, symlinks resolved
        return csv, _read_table(data_file(csv, "map file"), columns)


def _read_table(csv: Path, columns: list[str]) -> dict[str, np.ndarray]:
    """Named numeric columns of a small CSV map (stdlib csv: maps are small and
    pandas would dominate the start-up time of a validation)."""
    import csv as _csv

    try:
        with open(csv, newline="", encoding="utf-8") as f:
            rows = [r for r in _csv.reader(f) if r and not r[0].lstrip().startswith("#")]
    except FileNotFoundError:
        raise HevvalInputError(csv, "map file not found") from None
    except (UnicodeDecodeError, _csv.Error) as e:
        raise HevvalInputError(csv, f"not a readable CSV map: {e}") from None
    if not rows:
        raise HevvalInputError(csv, "empty map file")
    header = [h.strip() for h in rows[0]]
    body = rows[1:]
    if len(body) < 2:
        raise HevvalInputError(csv, "a map needs at least 2 rows")
    out = {}
    for c in columns:
        if c not in header:
            raise HevvalInputError(csv, f"missing column '{c}' (has: {', '.join(header)})")
        j = header.index(c)
        vals = np.empty(len(body))
        for k, r in enumerate(body):
            try:
                vals[k] = float(r[j])
            except (IndexError, ValueError):
                raise HevvalInputError(csv, f"column '{c}' has a missing or non-numeric value at data row {k + 1}") from None
            if not np.isfinite(vals[k]):
                raise HevvalInputError(csv, f"column '{c}' has a non-finite value at data row {k + 1}")
        out[c] = vals
    return out


def _increasing(csv: Path, name: str, x: np.ndarray) -> None:
    if np.any(np.diff(x) <= 0):
        i = int(np.argmax(np.diff(x) <= 0))
        raise HevvalInputError(csv, f"axis '{name}' is not strictly increasing at row {i + 2} ({x[i]} -> {x[i + 1]})")


def _curve(csv: Path, tab: dict, xcol: str, ycol: str, xscale: float = 1.0) -> Curve:
    x = tab[xcol] * xscale
    _increasing(csv, xcol, x)
    return Curve(x, tab[ycol].copy())


def _grid(csv: Path, tab: dict, xcol: str, ycol: str, zcol: str, xscale: float = 1.0, zscale: float = 1.0) -> Map2D:
    """A full rectilinear grid from long-format rows (any row order)."""
    xs, ys = np.unique(tab[xcol]), np.unique(tab[ycol])
    if xs.size < 2 or ys.size < 2:
        raise HevvalInputError(csv, f"map needs at least 2 values of '{xcol}' and of '{ycol}'")
    if len(tab[xcol]) != xs.size * ys.size:
        raise HevvalInputError(csv, f"map does not fill its {xs.size} x {ys.size} grid of '{xcol}' x '{ycol}' "
                                    f"({len(tab[xcol])} rows)")
    z = np.full((xs.size, ys.size), np.nan)
    i = np.searchsorted(xs, tab[xcol])
    j = np.searchsorted(ys, tab[ycol])
    z[i, j] = tab[zcol]
    if np.isnan(z).any():
        raise HevvalInputError(csv, f"map has duplicated ('{xcol}', '{ycol}') points")
    return Map2D(xs * xscale, ys.copy(), z * zscale)


# -- the loader ------------------------------------------------------------------------

def load_vehicle(directory: str | os.PathLike) -> Vehicle:
    """Load and check a vehicle directory (``vehicle.toml`` + CSV maps).

    Returns parameters in SI units (speeds in rad/s, torques in N m, powers in W,
    fuel in kg/s, capacity in A s).  Checks: monotonic axes, complete grids,
    positive efficiencies, inertias, masses and capacities, consistent sizes
    (one efficiency per gear), limits in order.  Any of :data:`SECTIONS` may be
    absent (a partial vehicle, e.g. only ``[battery]``): it is then None and the
    checks that need it are skipped; keys of :data:`SIMULATOR_ONLY` may be absent
    too and are asked for by :meth:`Vehicle.require_simulator`.
    """
    d = Path(directory)
    path = d / "vehicle.toml" if d.is_dir() else d
    if not path.exists():
        raise HevvalInputError(path, "vehicle file not found (a vehicle directory holds vehicle.toml)")
    doc = read_toml(path, "vehicle file")
    from hevval.core.schema import check_keys

    spec = vehicle_spec()
    for s in doc:
        if isinstance(spec.get(s), dict) and not isinstance(doc[s], dict):
            raise HevvalInputError(path, f"[{s}] must be a table")
    check_keys(path, doc, spec)
    if not any(s in doc for s in SECTIONS):
        raise HevvalInputError(path, "no subsystem section (give at least one of "
                                     + ", ".join(f"[{s}]" for s in SECTIONS) + ")")
    parts = {s: (_LOADERS[s](_Section(doc, s, path)) if s in doc else None) for s in SECTIONS}
    return Vehicle(name=str(doc.get("name", d.name)), path=str(path), raw=doc, **parts)


def _scaled(v: float | None, factor: float) -> float | None:
    return None if v is None else v * factor


def _below(sec: _Section, lo: str, hi: str) -> None:
    """``lo`` must be below ``hi`` where both keys are given."""
    if lo in sec.t and hi in sec.t and not sec.t[lo] < sec.t[hi]:
        raise HevvalInputError(sec.path, f"[{sec.name}] {lo} must be below {hi}")


def _engine(e: _Section) -> EngineParams:
    csv, fl = e.table("full_load", ["speed_rpm", "max_torque_Nm", "motoring_torque_Nm"])
    full_load = _curve(csv, fl, "speed_rpm", "max_torque_Nm", RPM)
    motoring = _curve(csv, fl, "speed_rpm", "motoring_torque_Nm", RPM)
    if np.any(full_load.y < 0) or np.any(motoring.y > 0):
        raise HevvalInputError(csv, "full-load torque must be >= 0 and motoring torque <= 0")
    csv, fm = e.table("fuel_map", ["speed_rpm", "torque_Nm", "fuel_rate_g_per_s"])
    fuel_map = _grid(csv, fm, "speed_rpm", "torque_Nm", "fuel_rate_g_per_s", RPM, 1e-3)
    if np.any(fuel_map.z < 0):
        raise HevvalInputError(csv, "fuel rate must not be negative")
    params = EngineParams(
        full_load=full_load, motoring=motoring, fuel_map=fuel_map,
        inertia=e.positive("inertia_kgm2"), idle_speed=_scaled(e.positive("idle_speed_rpm"), RPM),
        max_speed=_scaled(e.positive("max_speed_rpm"), RPM),
        fuel_lhv=e.positive("fuel_lhv_MJ_per_kg", default=42.8) * 1e6,
        fuel_density=e.positive("fuel_density_kg_per_m3", default=835.0),
    )
    _below(e, "idle_speed_rpm", "max_speed_rpm")
    return params


def _motor(m: _Section) -> MotorParams:
    max_t = min_t = None  # the torque limits: simulator only
    if "torque_limits" in m.t:
        csv, tl = m.table("torque_limits", ["speed_rpm", "max_torque_Nm", "min_torque_Nm"])
        max_t = _curve(csv, tl, "speed_rpm", "max_torque_Nm", RPM)
        min_t = _curve(csv, tl, "speed_rpm", "min_torque_Nm", RPM)
        if np.any(max_t.y < 0) or np.any(min_t.y > 0):
            raise HevvalInputError(csv, "max_torque_Nm must be >= 0 and min_torque_Nm <= 0")
    csv, pm = m.table("power_map", ["speed_rpm", "torque_Nm", "electric_power_W"])
    power_map = _grid(csv, pm, "speed_rpm", "torque_Nm", "electric_power_W", RPM)
    # efficiency must be positive and below 1 in both quadrants: P_el > P_mech when motoring,
    # |P_el| < |P_mech| when generating
    w, tq = np.meshgrid(power_map.x, power_map.y, indexing="ij")
    p_mech = w * tq
    if np.any(power_map.z < p_mech - 1e-6):
        i, j = np.argwhere(power_map.z < p_mech - 1e-6)[0]
        raise HevvalInputError(csv, f"electric power below mechanical power at {power_map.x[i] / RPM:.0f} rpm, "
                                    f"{power_map.y[j]:.0f} N m (efficiency above 1)")
    return MotorParams(max_torque=max_t, min_torque=min_t, power_map=power_map,
                       inertia=m.positive("inertia_kgm2"), time_constant=m.positive("time_constant_s", 0.02))


def _battery(b: _Section) -> BatteryParams:
    csv, bt = b.table("table", ["soc", "ocv_V", "r_discharge_ohm", "r_charge_ohm"])
    _increasing(csv, "soc", bt["soc"])
    for c in ("ocv_V", "r_discharge_ohm", "r_charge_ohm"):
        if np.any(bt[c] <= 0):
            raise HevvalInputError(csv, f"column '{c}' must be positive")
    params = BatteryParams(
        soc=bt["soc"], ocv=bt["ocv_V"], r_discharge=bt["r_discharge_ohm"], r_charge=bt["r_charge_ohm"],
        capacity=b.positive("capacity_Ah") * 3600.0,
        coulombic_efficiency=b.num("coulombic_efficiency", 0.5, 1.0, default=1.0),
        soc_min=b.num("soc_min", 0.0, 1.0), soc_max=b.num("soc_max", 0.0, 1.0),
        voltage_min=b.positive("voltage_min_V"), voltage_max=b.positive("voltage_max_V"),
        aux_power=b.num("aux_power_W", 0.0, None, default=0.0),
    )
    _below(b, "soc_min", "soc_max")
    _below(b, "voltage_min_V", "voltage_max_V")
    return params


def _clutch(c: _Section) -> ClutchParams:
    csv, ct = c.table("torque_curve", ["position_rad", "torque_Nm"])
    curve = _curve(csv, ct, "position_rad", "torque_Nm")
    if np.any(np.diff(curve.y) < 0) or curve.y[0] < 0:
        raise HevvalInputError(csv, "clutch torque must be >= 0 and non-decreasing with position")
    return ClutchParams(
        torque_curve=curve, position_max=float(curve.x[-1]),
        actuator_time_constant=c.positive("actuator_time_constant_s"),
        static_friction_factor=c.num("static_friction_factor", 1.0, 3.0),
        lock_speed_threshold=_scaled(c.positive("lock_speed_threshold_rpm"), RPM),
    )


def _amt(a: _Section) -> AmtParams:
    path = a.path
    ratios, effs = a.array("ratios"), a.array("efficiencies")
    if ratios.size != effs.size:
        raise HevvalInputError(path, f"[amt] {ratios.size} ratios but {effs.size} efficiencies")
    if np.any(ratios <= 0) or np.any(np.diff(ratios) >= 0):
        raise HevvalInputError(path, "[amt] ratios must be positive and decreasing from first gear")
    if np.any(effs <= 0) or np.any(effs > 1):
        raise HevvalInputError(path, "[amt] efficiencies must be in (0, 1]")
    return AmtParams(
        ratios=ratios, efficiencies=effs, input_inertia=a.positive("input_inertia_kgm2"),
        disengage_torque_threshold=a.positive("disengage_torque_threshold_Nm"),
        sync_speed_window=_scaled(a.positive("sync_speed_window_rpm"), RPM),
        min_speed_testing_time=a.positive("min_speed_testing_time_s"),
    )


def _body(v: _Section) -> BodyParams:
    return BodyParams(
        mass=v.positive("mass_kg"), wheel_radius=v.positive("wheel_radius_m"),
        wheel_inertia=v.num("wheel_inertia_kgm2", 0.0), road_load_a=v.num("road_load_A_N", 0.0),
        road_load_b=v.num("road_load_B_N_per_mps", 0.0), road_load_c=v.num("road_load_C_N_per_mps2", 0.0),
        final_drive_ratio=v.positive("final_drive_ratio"),
        final_drive_efficiency=v.num("final_drive_efficiency", 0.01, 1.0),
    )


_LOADERS = {"engine": _engine, "motor": _motor, "battery": _battery, "clutch": _clutch, "amt": _amt,
            "body": _body}


def default_vehicle_dir() -> Path:
    """The shipped reference bus (``datasets/vehicles/reference_bus``)."""
    from hevval.core.resources import reference_vehicle_dir

    return reference_vehicle_dir()
