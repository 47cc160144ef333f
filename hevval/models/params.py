"""The vehicle directory: ``vehicle.toml`` plus CSV maps, loaded into typed,
checked parameters in SI units.

Keys in ``vehicle.toml`` carry their unit in the name (``idle_speed_rpm``,
``inertia_kgm2``) so the file reads on its own; :func:`load_vehicle` converts
everything to SI.  Map CSVs are long-format tables (one row per grid point);
2-D maps must fill their grid completely.  Every problem is reported as a
:class:`~hevval.errors.HevvalInputError` naming the file and the key or column.
Sections the models do not know (``[hcu]``, ``[driver]``, ...) are kept in
:attr:`Vehicle.raw` for the simulator.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hevval.errors import HevvalInputError, read_toml
from hevval.models.maps import Curve, Map2D

RPM = 2.0 * math.pi / 60.0
G = 9.80665  # standard gravity [m/s^2]


@dataclass(frozen=True)
class EngineParams:
    full_load: Curve  # max torque [N m] vs speed [rad/s]
    motoring: Curve  # closed-throttle (friction) torque [N m, <= 0] vs speed [rad/s]
    fuel_map: Map2D  # fuel rate [kg/s] on speed [rad/s] x torque [N m]
    inertia: float  # [kg m^2]
    idle_speed: float  # [rad/s]
    max_speed: float  # [rad/s]
    fuel_lhv: float  # lower heating value [J/kg]
    fuel_density: float  # [kg/m^3]


@dataclass(frozen=True)
class MotorParams:
    max_torque: Curve  # [N m] vs speed [rad/s], >= 0
    min_torque: Curve  # [N m] vs speed [rad/s], <= 0 (regeneration limit)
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
    soc_min: float
    soc_max: float
    voltage_min: float  # [V]
    voltage_max: float  # [V]
    aux_power: float  # electrical auxiliaries on the battery bus [W], drawn


@dataclass(frozen=True)
class ClutchParams:
    torque_curve: Curve  # transmissible torque [N m] vs actuator position [rad]
    position_max: float  # fully closed [rad]; 0 is fully open
    actuator_time_constant: float  # [s], eq. (12)
    static_friction_factor: float  # gamma > 1: static / kinetic capacity
    lock_speed_threshold: float  # slip speed below which the clutch may lock [rad/s]


@dataclass(frozen=True)
class AmtParams:
    ratios: np.ndarray  # i_g per gear 1..N
    efficiencies: np.ndarray  # per gear, 0..1
    input_inertia: float  # input shaft incl. clutch driven plate [kg m^2]
    disengage_torque_threshold: float  # |T| below which a gear may be pulled out [N m]
    sync_speed_window: float  # speed error accepted for engagement [rad/s]
    min_speed_testing_time: float  # [s]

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


@dataclass(frozen=True)
class Vehicle:
    name: str
    path: str | None
    engine: EngineParams
    motor: MotorParams
    battery: BatteryParams
    clutch: ClutchParams
    amt: AmtParams
    body: BodyParams
    raw: dict = field(default_factory=dict)


# -- reading helpers -------------------------------------------------------------------

class _Section:
    """Typed access to one TOML table, with errors naming file and key."""

    def __init__(self, doc: dict, name: str, path: Path):
        self.name, self.path = name, path
        table = doc.get(name)
        if not isinstance(table, dict):
            raise HevvalInputError(path, f"missing section [{name}]")
        self.t = table

    def num(self, key: str, lo: float | None = None, hi: float | None = None, default=None) -> float:
        if key not in self.t:
            if default is not None:
                return float(default)
            raise HevvalInputError(self.path, f"[{self.name}] missing '{key}'")
        v = self.t[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise HevvalInputError(self.path, f"[{self.name}] '{key}' must be a number, got {v!r}")
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise HevvalInputError(self.path, f"[{self.name}] '{key}' = {v} outside [{lo}, {hi}]")
        return float(v)

    def positive(self, key: str, default=None) -> float:
        v = self.num(key, default=default)
        if v <= 0:
            raise HevvalInputError(self.path, f"[{self.name}] '{key}' must be positive, got {v}")
        return v

    def array(self, key: str) -> np.ndarray:
        v = self.t.get(key)
        if not isinstance(v, list) or not v or not all(isinstance(x, (int, float)) for x in v):
            raise HevvalInputError(self.path, f"[{self.name}] '{key}' must be a list of numbers")
        return np.asarray(v, dtype=float)

    def table(self, key: str, columns: list[str]) -> tuple[Path, dict[str, np.ndarray]]:
        from hevval.schema import data_file, inside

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
    (one efficiency per gear), limits in order.
    """
    d = Path(directory)
    path = d / "vehicle.toml" if d.is_dir() else d
    if not path.exists():
        raise HevvalInputError(path, "vehicle file not found (a vehicle directory holds vehicle.toml)")
    doc = read_toml(path, "vehicle file")

    e = _Section(doc, "engine", path)
    csv, fl = e.table("full_load", ["speed_rpm", "max_torque_Nm", "motoring_torque_Nm"])
    full_load = _curve(csv, fl, "speed_rpm", "max_torque_Nm", RPM)
    motoring = _curve(csv, fl, "speed_rpm", "motoring_torque_Nm", RPM)
    if np.any(full_load.y < 0) or np.any(motoring.y > 0):
        raise HevvalInputError(csv, "full-load torque must be >= 0 and motoring torque <= 0")
    csv, fm = e.table("fuel_map", ["speed_rpm", "torque_Nm", "fuel_rate_g_per_s"])
    fuel_map = _grid(csv, fm, "speed_rpm", "torque_Nm", "fuel_rate_g_per_s", RPM, 1e-3)
    if np.any(fuel_map.z < 0):
        raise HevvalInputError(csv, "fuel rate must not be negative")
    engine = EngineParams(
        full_load=full_load, motoring=motoring, fuel_map=fuel_map,
        inertia=e.positive("inertia_kgm2"), idle_speed=e.positive("idle_speed_rpm") * RPM,
        max_speed=e.positive("max_speed_rpm") * RPM,
        fuel_lhv=e.positive("fuel_lhv_MJ_per_kg", default=42.8) * 1e6,
        fuel_density=e.positive("fuel_density_kg_per_m3", default=835.0),
    )
    if engine.idle_speed >= engine.max_speed:
        raise HevvalInputError(path, "[engine] idle_speed_rpm must be below max_speed_rpm")

    m = _Section(doc, "motor", path)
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
    motor = MotorParams(max_torque=max_t, min_torque=min_t, power_map=power_map,
                        inertia=m.positive("inertia_kgm2"), time_constant=m.positive("time_constant_s", 0.02))

    b = _Section(doc, "battery", path)
    csv, bt = b.table("table", ["soc", "ocv_V", "r_discharge_ohm", "r_charge_ohm"])
    _increasing(csv, "soc", bt["soc"])
    for c in ("ocv_V", "r_discharge_ohm", "r_charge_ohm"):
        if np.any(bt[c] <= 0):
            raise HevvalInputError(csv, f"column '{c}' must be positive")
    battery = BatteryParams(
        soc=bt["soc"], ocv=bt["ocv_V"], r_discharge=bt["r_discharge_ohm"], r_charge=bt["r_charge_ohm"],
        capacity=b.positive("capacity_Ah") * 3600.0,
        coulombic_efficiency=b.num("coulombic_efficiency", 0.5, 1.0, default=1.0),
        soc_min=b.num("soc_min", 0.0, 1.0), soc_max=b.num("soc_max", 0.0, 1.0),
        voltage_min=b.positive("voltage_min_V"), voltage_max=b.positive("voltage_max_V"),
        aux_power=b.num("aux_power_W", 0.0, None, default=0.0),
    )
    if battery.soc_min >= battery.soc_max or battery.voltage_min >= battery.voltage_max:
        raise HevvalInputError(path, "[battery] soc_min/voltage_min must be below soc_max/voltage_max")

    c = _Section(doc, "clutch", path)
    csv, ct = c.table("torque_curve", ["position_rad", "torque_Nm"])
    curve = _curve(csv, ct, "position_rad", "torque_Nm")
    if np.any(np.diff(curve.y) < 0) or curve.y[0] < 0:
        raise HevvalInputError(csv, "clutch torque must be >= 0 and non-decreasing with position")
    clutch = ClutchParams(
        torque_curve=curve, position_max=float(curve.x[-1]),
        actuator_time_constant=c.positive("actuator_time_constant_s"),
        static_friction_factor=c.num("static_friction_factor", 1.0, 3.0),
        lock_speed_threshold=c.positive("lock_speed_threshold_rpm") * RPM,
    )

    a = _Section(doc, "amt", path)
    ratios, effs = a.array("ratios"), a.array("efficiencies")
    if ratios.size != effs.size:
        raise HevvalInputError(path, f"[amt] {ratios.size} ratios but {effs.size} efficiencies")
    if np.any(ratios <= 0) or np.any(np.diff(ratios) >= 0):
        raise HevvalInputError(path, "[amt] ratios must be positive and decreasing from first gear")
    if np.any(effs <= 0) or np.any(effs > 1):
        raise HevvalInputError(path, "[amt] efficiencies must be in (0, 1]")
    amt = AmtParams(
        ratios=ratios, efficiencies=effs, input_inertia=a.positive("input_inertia_kgm2"),
        disengage_torque_threshold=a.positive("disengage_torque_threshold_Nm"),
        sync_speed_window=a.positive("sync_speed_window_rpm") * RPM,
        min_speed_testing_time=a.positive("min_speed_testing_time_s"),
    )

    v = _Section(doc, "body", path)
    body = BodyParams(
        mass=v.positive("mass_kg"), wheel_radius=v.positive("wheel_radius_m"),
        wheel_inertia=v.num("wheel_inertia_kgm2", 0.0), road_load_a=v.num("road_load_A_N", 0.0),
        road_load_b=v.num("road_load_B_N_per_mps", 0.0), road_load_c=v.num("road_load_C_N_per_mps2", 0.0),
        final_drive_ratio=v.positive("final_drive_ratio"),
        final_drive_efficiency=v.num("final_drive_efficiency", 0.01, 1.0),
    )
    return Vehicle(name=str(doc.get("name", d.name)), path=str(path), engine=engine, motor=motor,
                   battery=battery, clutch=clutch, amt=amt, body=body, raw=doc)


def default_vehicle_dir() -> Path:
    """The shipped reference bus (``datasets/vehicles/reference_bus``)."""
    here = Path(__file__).resolve().parents[2] / "datasets" / "vehicles" / "reference_bus"
    return here
