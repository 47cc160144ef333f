"""The six subsystem checks of the paper's Table 2, written as data.

Each :class:`Check` names the measured channels that drive its model
(``inputs``, plus ``initial``: channels of which only the first sample is
used), the sections of the vehicle file it needs (``needs``), the model
function, and the measured channel its output is compared with.  An initial
value may also be given instead of measured (``--soc0``, :mod:`hevval.validation.initial`).  The model sees the run only through :class:`Inputs`, which refuses any
channel the check does not declare, so a check cannot quietly use more of the
measurement than Table 2 allows.  Adding a check is adding an entry to
:data:`CHECKS`.

Each check also declares where its model is *undefined* (:class:`Undefined`, e.g. the AMT
in neutral): those samples are not scored, by the declaration.  A NaN from the model
anywhere else is a model failure: it counts against the coverage and the report says
where it happened.  A check whose output has a total the paper judges (Table 5) names it
(``totals``): fuel mass, battery energy and charge in and out, distance.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable, Mapping

import numpy as np

from hevval.models.params import Vehicle
from hevval.core.run import Run

#: cutoff [Hz] of the zero-phase low-pass applied before differentiating a
#: measured speed for an inertial torque (J dw/dt)
DERIVATIVE_CUTOFF = 2.0


class Inputs:
    """Read-only view of the declared input channels of one check."""

    def __init__(self, run: Run, inputs: tuple[str, ...], initial: tuple[str, ...],
                 given: Mapping[str, float] | None = None, rate: float | None = None):
        self._run, self._inputs, self._initial = run, inputs, initial
        self._given = dict(given or {})  # initial values given by the user, not measured
        self.t = run.t
        self.rate = run.rate if rate is None else float(rate)  # [Hz] of the grid

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._inputs:
            raise KeyError(f"channel '{name}' is not an input of this check")
        return self._run[name]

    def initial(self, name: str) -> float:
        if name not in self._initial:
            raise KeyError(f"channel '{name}' is not an initial value of this check")
        if name in self._given:
            return float(self._given[name])
        return float(self._run[name][0])


@dataclass(frozen=True)
class Undefined:
    """A part of a run where a check's model is not defined: its samples are not scored."""

    what: str  # the state, e.g. "neutral (amt.gear = 0)"
    why: str  # the modelling reason, citing the paper
    where: Callable[[Inputs], np.ndarray]  # True at the grid samples where the model is undefined


@dataclass(frozen=True)
class TotalsInput:
    """What a check's totals are computed from, on the check's grid: time [s], the measured and
    simulated output, the samples scored (``ok``), the check's inputs, the vehicle and
    ``context(name)``: another channel of the run at the check's instants (None if absent)."""

    t: np.ndarray
    experiment: np.ndarray
    simulation: np.ndarray
    ok: np.ndarray
    x: Inputs
    vehicle: Vehicle
    context: Callable[[str], np.ndarray | None]


@dataclass(frozen=True)
class Check:
    name: str
    title: str
    inputs: tuple[str, ...]
    initial: tuple[str, ...]
    output: str
    model: Callable[[Inputs, Vehicle], np.ndarray]
    equations: str
    verifies: str  # which parameters a good fit vouches for
    needs: tuple[str, ...] = ()  # sections of vehicle.toml the model reads
    undefined: tuple[Undefined, ...] = ()  # where the model is not defined (not scored)
    totals: Callable[[TotalsInput], list] | None = None  # -> [hevval.metrics.totals.Total]

    @property
    def required(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(self.inputs + self.initial + (self.output,)))

    def channels_needed(self, given: Mapping[str, float] | None = None) -> tuple[str, ...]:
        """The measured channels the check needs when the initial values in ``given`` are supplied."""
        return tuple(n for n in self.required if n not in (given or {}) or n in self.inputs or n == self.output)


# -- the models behind each check --------------------------------------------------

def _battery_voltage(x: Inputs, v: Vehicle) -> np.ndarray:
    from hevval.models import battery

    i = x["battery.current"]
    soc = battery.soc_from_current(x.t, i, x.initial("battery.soc"), v.battery)
    return battery.model_voltage(x.t, i, soc, v)  # eq. (8), or the RC model [battery] model selects


def _battery_current(x: Inputs, v: Vehicle) -> np.ndarray:
    from hevval.models import motor

    p_el = motor.electric_power(x["motor.torque"], x["motor.speed"], v.motor) + v.battery.aux_power
    # the bus draws p_el from the pack; with + = charging, I = -P / V_b
    return -p_el / x["battery.voltage"]


def _soc(x: Inputs, v: Vehicle) -> np.ndarray:
    from hevval.models import battery

    return battery.soc_from_current(x.t, x["battery.current"], x.initial("battery.soc"), v.battery)


def _meter_value(v: Vehicle, meter: dict, key: str) -> float | None:
    """``[fuel_meter] key`` of the vehicle [s]: None when absent, else a finite number >= 0."""
    from hevval.core.schema import number

    val = meter.get(key)
    return None if val is None else number(v.path, f"[fuel_meter] {key}", val, lo=0.0)


def _fuel_rate(x: Inputs, v: Vehicle) -> np.ndarray:
    from hevval.models import engine

    w = x["engine.speed"]
    rate = engine.fuel_rate(engine.torque(x["engine.throttle"], w, v.engine), w, v.engine)
    meter = v.raw.get("fuel_meter") or {}
    tau, delay = (_meter_value(v, meter, k) for k in ("time_constant_s", "dead_time_s"))
    if delay:  # an identified meter (hevval identify fuel-meter): compare through it
        from hevval.models.dynamics import dead_time

        rate = dead_time(rate, 1.0 / x.rate, float(delay))
    if tau:
        from hevval.models.dynamics import first_order_lag

        rate = first_order_lag(rate, 1.0 / x.rate, float(tau), initial=float(rate[0]))
    return rate


def _amt_torque(x: Inputs, v: Vehicle) -> np.ndarray:
    from hevval.models import amt, clutch, engine
    from hevval.core.filters import derivative

    w_e = x["engine.speed"]
    t_e = engine.torque(x["engine.throttle"], w_e, v.engine)
    alpha_e = derivative(w_e, x.rate, DERIVATIVE_CUTOFF)
    # What the engine side offers the clutch: its torque less what accelerates its own inertia.
    demand = t_e - v.engine.inertia * alpha_e
    t_c, state = clutch.transmitted_torque(demand, x["clutch.position"], v.clutch)
    # While locked the input shaft turns with the engine, so its and the rotor's inertia
    # load the shaft too; while slipping the input-shaft speed is not an input of the
    # check and their (small) inertial torque is left out.
    j_in = v.amt.input_inertia + v.motor.inertia
    t_in = t_c + x["motor.torque"] - np.where(state == clutch.LOCK, j_in * alpha_e, 0.0)
    return amt.output_torque(t_in, x["amt.gear"], v.amt)


def _vehicle_speed(x: Inputs, v: Vehicle) -> np.ndarray:
    from hevval.models import vehicle

    return vehicle.speed_from_output_torque(x.t, x["amt.output_torque"], x["vehicle.brake_torque"],
                                            x.initial("vehicle.speed"), v.body)


# -- where a model is undefined ------------------------------------------------------

NEUTRAL = Undefined(
    "neutral (amt.gear = 0)",
    "eq. (16) carries no torque through neutral; what the output shaft measures then is the "
    "synchroniser's and the output side's inertial torque during a shift, a transient the paper "
    "does not validate by comparison (Section 4.3)",
    lambda x: np.rint(x["amt.gear"]) == 0)


# -- cycle totals (Table 5) -----------------------------------------------------------

def _fuel_totals(s: TotalsInput) -> list:
    from hevval.metrics.totals import Total, integral

    out = [Total("total_fuel", integral(s.t, s.experiment, s.ok), integral(s.t, s.simulation, s.ok))]
    v = s.context("vehicle.speed")
    if v is not None:
        ok = s.ok & np.isfinite(v)
        km = integral(s.t, v, ok) / 1e3
        if km > 0:  # L/100 km: fuel mass / density per distance, the same distance for both
            rho = s.vehicle.engine.fuel_density
            per = lambda y: 100.0 * integral(s.t, y, ok) / rho * 1e3 / km  # noqa: E731
            out.append(Total("total_fuel_per_100km", per(s.experiment), per(s.simulation)))
    return out


def _battery_totals(s: TotalsInput) -> list:
    from hevval.metrics.totals import Total, integral, positive

    v = s.x["battery.voltage"]
    kj = lambda y: integral(s.t, y, s.ok) / 1e3  # noqa: E731
    ah = lambda y: integral(s.t, y, s.ok) / 3600.0  # noqa: E731
    e, m = s.experiment, s.simulation
    return [Total("total_energy_stored", kj(positive(v * e)), kj(positive(v * m))),
            Total("total_energy_drawn", kj(positive(-v * e)), kj(positive(-v * m))),
            Total("total_charge_in", ah(positive(e)), ah(positive(m))),
            Total("total_charge_out", ah(positive(-e)), ah(positive(-m)))]


def _distance_total(s: TotalsInput) -> list:
    from hevval.metrics.totals import Total, integral

    return [Total("total_distance", integral(s.t, s.experiment, s.ok) / 1e3, integral(s.t, s.simulation, s.ok) / 1e3)]


CHECKS: tuple[Check, ...] = (
    Check("battery_voltage", "Battery voltage", ("battery.current",), ("battery.soc",), "battery.voltage",
          _battery_voltage, "(8), (9), (11)", "open-circuit voltage and charge/discharge resistance vs SOC",
          needs=("battery",)),
    Check("battery_current", "Battery current", ("motor.torque", "motor.speed", "battery.voltage"), (),
          "battery.current", _battery_current, "(6), (7), (10)", "motor/inverter electric power map",
          needs=("motor", "battery"), totals=_battery_totals),
    Check("soc", "State of charge", ("battery.current",), ("battery.soc",), "battery.soc",
          _soc, "(11)", "capacity and coulombic efficiency", needs=("battery",)),
    Check("fuel_rate", "Fuel rate", ("engine.throttle", "engine.speed"), (), "engine.fuel_rate",
          _fuel_rate, "(2), (3)", "engine torque and fuel maps", needs=("engine",), totals=_fuel_totals),
    Check("amt_torque", "AMT output torque",
          ("engine.throttle", "engine.speed", "clutch.position", "motor.torque", "amt.gear"), (),
          "amt.output_torque", _amt_torque, "(2), (13)-(16)",
          "engine torque map, inertias, clutch torque curve, gear ratios and efficiencies",
          needs=("engine", "clutch", "amt", "motor"), undefined=(NEUTRAL,)),
    Check("vehicle_speed", "Vehicle speed", ("amt.output_torque", "vehicle.brake_torque"), ("vehicle.speed",),
          "vehicle.speed", _vehicle_speed, "(23)-(27)", "final drive, wheel radius, mass, road load",
          needs=("body",), totals=_distance_total),
)

BY_NAME = {c.name: c for c in CHECKS}


def select(names: str | Iterable[str] | None) -> tuple[Check, ...]:
    """The checks named in ``names`` (a comma-separated string or names), in
    Table 2 order; None or empty: all of :data:`CHECKS`.  An unknown name is a
    :class:`~hevval.core.errors.HevvalInputError` listing the known ones."""
    from hevval.core.errors import HevvalInputError

    if names is None:
        return CHECKS
    if isinstance(names, str):
        names = names.split(",")
    wanted = [n.strip() for n in names if n.strip()]
    if not wanted:
        return CHECKS
    unknown = [n for n in wanted if n not in BY_NAME]
    if unknown:
        raise HevvalInputError(None, f"--checks: unknown check(s) {', '.join(unknown)} "
                                     f"(known: {', '.join(BY_NAME)})")
    return tuple(c for c in CHECKS if c.name in wanted)
