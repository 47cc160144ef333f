"""The true plant of the emulated bench: perturbed parameters and higher-fidelity
components -- everything that makes a real bus differ from its nominal model.

The true plant is a vehicle (:func:`true_vehicle`) that the simulator runs in its loop,
so every variant acts on the dynamics and on what the HCU sees, not on the recorded
trajectories afterwards:

* the RC2 battery with OCV hysteresis (:mod:`hevval.sim.battery_rc`): its polarisation
  lowers the discharge power limit the HCU is given;
* the compliant driveline with backlash (:mod:`hevval.sim.shaft`): the torque flange reads
  the shaft's ringing and clunks, the vehicle feels them;
* the engine's transport delay (:mod:`hevval.sim.engine_delay`): the idle and speed PIs
  control a plant with dead time;
* clutch friction varying with slip speed and facing temperature
  (:mod:`hevval.sim.clutch_friction`): the HCU's engagement commands a nominal curve.

Only the firing ripple on the flange (``hevval/emulate/driveline.py``) is added at the
sensor, where a real one picks it up.

Parameter tolerances (:class:`Tolerances`) are half-widths; each factor is
drawn from a normal distribution with sigma = tolerance / 2, clipped at the
tolerance, from the seed.  They are the spreads an engineer would expect
between a bus on the bench and its data sheet.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import numpy as np

from hevval.emulate.battery import RcBattery, rc_vehicle
from hevval.emulate.driveline import Driveline, crank_angle
from hevval.models.maps import Curve, Map2D
from hevval.models.params import Vehicle


@dataclass(frozen=True)
class Tolerances:
    """Relative half-widths of the parameter spread."""

    mass: float = 0.015  # payload and fuel level
    road_load_a: float = 0.05  # tyre pressure and temperature
    road_load_c: float = 0.05  # body fit, ambient air
    fuel_map: float = 0.015  # engine-to-engine spread of fuel flow
    full_load: float = 0.02  # engine torque
    motor_losses: float = 0.08  # inverter/motor loss spread
    battery_resistance: float = 0.10  # cell-to-cell and ageing
    battery_capacity: float = 0.03
    inertia: float = 0.10  # rotating inertias
    clutch_capacity: float = 0.08  # friction coefficient of the facing


@dataclass(frozen=True)
class EngineTruth:
    """The real engine's dead time between the ECU's command and the crank torque [s]: half a
    firing interval, combustion to torque and the ECU/CAN cycle, about 55 ms at idle and 30 ms
    at 1200 rpm, where engagements and shifts run (docs/simulate.md, "true-plant variants");
    30 ms also keeps the speed PI, tuned without a delay, damped (it is unstable from 50 ms)."""

    transport_delay_s: float = 0.03


@dataclass(frozen=True)
class ClutchTruth:
    """The real facing's friction: +5 % kinetic mu from zero to 100 rpm slip (organic
    facings: a mildly rising mu-v curve) and a fade of 0.15 %/K above 200 degC
    (docs/simulate.md, "true-plant variants")."""

    slip_gain: float = 0.05
    fade_per_K: float = 0.0015


@dataclass(frozen=True)
class Imperfections:
    """Switches for each effect of the emulated bench (all on by default)."""

    perturb: bool = True  # parameters within Tolerances
    rc_battery: bool = True  # RC branches instead of R-int
    hysteresis: bool = True  # OCV hysteresis (with rc_battery)
    compliance: bool = True  # compliant driveline with backlash in the true plant's dynamics (sim/shaft.py)
    engine_delay: bool = True  # engine transport delay in the true plant (sim/engine_delay.py)
    clutch_friction: bool = True  # clutch mu varying with slip speed and facing temperature (sim/clutch_friction.py)
    ripple: bool = True  # engine firing ripple on the measured output torque
    noise: bool = True  # sensor noise
    quantisation: bool = True  # sensor/CAN resolution
    offsets: bool = True  # sensor offsets and gain errors
    fuel_meter_lag: bool = True  # slow fuel flow meter
    jitter: bool = True  # sample-time jitter of CAN frames
    drops: bool = True  # occasional dropped CAN frames
    clock_offset: bool = True  # constant offset between CAN logger and bench DAQ
    tolerances: Tolerances = field(default_factory=Tolerances)
    battery: RcBattery = field(default_factory=RcBattery)
    driveline: Driveline = field(default_factory=Driveline)
    engine: EngineTruth = field(default_factory=EngineTruth)
    clutch: ClutchTruth = field(default_factory=ClutchTruth)

    @classmethod
    def none(cls) -> "Imperfections":
        """A perfect bench: the nominal plant measured exactly (at the logged rates)."""
        flags = {k: False for k, v in asdict(cls()).items() if isinstance(v, bool)}
        return cls(**flags)

    def without(self, *names: str) -> "Imperfections":
        return replace(self, **{n: False for n in names})


def _factor(rng: np.random.Generator, tol: float) -> float:
    return float(1.0 + np.clip(rng.normal(0.0, tol / 2), -tol, tol))


def perturb_vehicle(v: Vehicle, rng: np.random.Generator, tol: Tolerances) -> tuple[Vehicle, dict]:
    """A copy of ``v`` with each toleranced parameter scaled by a drawn factor; returns (vehicle, factors)."""
    f = {name: _factor(rng, getattr(tol, name)) for name in (
        "mass", "road_load_a", "road_load_c", "fuel_map", "full_load", "motor_losses",
        "battery_resistance", "battery_capacity", "inertia", "clutch_capacity")}
    e, m, b, c, a, body = v.engine, v.motor, v.battery, v.clutch, v.amt, v.body
    w, tq = np.meshgrid(m.power_map.x, m.power_map.y, indexing="ij")
    p_mech = w * tq
    losses = m.power_map.z - p_mech
    engine = replace(e, fuel_map=Map2D(e.fuel_map.x, e.fuel_map.y, e.fuel_map.z * f["fuel_map"]),
                     full_load=Curve(e.full_load.x, e.full_load.y * f["full_load"]),
                     inertia=e.inertia * f["inertia"])
    motor = replace(m, power_map=Map2D(m.power_map.x, m.power_map.y, p_mech + losses * f["motor_losses"]),
                    inertia=m.inertia * f["inertia"])
    battery = replace(b, r_charge=b.r_charge * f["battery_resistance"],
                      r_discharge=b.r_discharge * f["battery_resistance"], capacity=b.capacity * f["battery_capacity"])
    clutch = replace(c, torque_curve=Curve(c.torque_curve.x, c.torque_curve.y * f["clutch_capacity"]))
    amt = replace(a, input_inertia=a.input_inertia * f["inertia"])
    body = replace(body, mass=body.mass * f["mass"], road_load_a=body.road_load_a * f["road_load_a"],
                   road_load_c=body.road_load_c * f["road_load_c"])
    return replace(v, engine=engine, motor=motor, battery=battery, clutch=clutch, amt=amt, body=body), f


def true_vehicle(truth: Vehicle, imperfections: Imperfections) -> Vehicle:
    """``truth`` (the perturbed vehicle) with the higher-fidelity components that
    ``imperfections`` switches on, as the simulator reads them from a vehicle file
    (``[battery] model = "rc2"``, ``[driveline] model = "compliant"`` with the vehicle's own
    stiffness, damping and backlash, ``[plant] engine_transport_delay_s``, ``[clutch]
    friction_slip_gain`` and ``friction_fade_per_K``)."""
    import copy

    imp = imperfections
    plant = rc_vehicle(truth, imp.battery, hysteresis=imp.hysteresis) if imp.rc_battery else truth
    raw = copy.deepcopy(plant.raw)
    if imp.compliance:
        raw.setdefault("driveline", {})["model"] = "compliant"
    if imp.engine_delay:
        raw.setdefault("plant", {})["engine_transport_delay_s"] = imp.engine.transport_delay_s
    if imp.clutch_friction:
        raw.setdefault("clutch", {}).update(friction_slip_gain=imp.clutch.slip_gain,
                                            friction_fade_per_K=imp.clutch.fade_per_K)
    return replace(plant, raw=raw)


@dataclass(frozen=True)
class TruePlant:
    """What really happened on the bench, at the simulation step."""

    run: object  # hevval.core.run.Run: every channel, true values
    vehicle: Vehicle  # the true (perturbed) parameters
    factors: dict  # the drawn parameter factors
    mu_star: float
    summary: object  # hevval.sim Summary of the true-plant run


def true_plant(cycle, seed: int, imperfections: Imperfections = Imperfections(), vehicle=None,
               soc0: float = 0.6, dt: float = 0.01) -> TruePlant:
    """Run the true plant over ``cycle`` (name, path or Cycle).

    The HCU is the nominal one (mu* found on the nominal vehicle, then the
    online PI adapts), as on a real bench where the controller is calibrated
    on the model and meets the hardware.
    """
    from hevval.models import amt as amt_model
    from hevval.models.params import default_vehicle_dir, load_vehicle
    from hevval.sim.cycles import Cycle, load_cycle
    from hevval.sim.simulate import find_mu, setup, simulate

    rng = np.random.default_rng([seed, 0])
    nominal = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle or default_vehicle_dir())
    cyc = cycle if isinstance(cycle, Cycle) else load_cycle(cycle)
    truth, factors = perturb_vehicle(nominal, rng, imperfections.tolerances) if imperfections.perturb else (nominal, {})
    mu_star, _ = find_mu(cyc, setup(nominal, soc0=soc0, dt=dt))
    plant = true_vehicle(truth, imperfections)
    sim = simulate(cyc, setup(plant, soc0=soc0, dt=dt, calibration=nominal), soc0=soc0, mu=mu_star, dt=dt)
    run = sim.run
    t = run.t
    new = {}
    new["engine.crank_angle"] = crank_angle(t, run["engine.speed"])
    # the ripple is evaluated at the sensor's sample instants (sensors.py); keep what it needs
    new["amt.ratio_eff"] = amt_model.output_torque(np.ones(t.size), run["amt.gear"], truth.amt)
    run = run.with_channels(new, kinds={"engine.crank_angle": "continuous", "amt.ratio_eff": "continuous"})
    return TruePlant(run=run, vehicle=truth, factors=factors, mu_star=mu_star, summary=sim.summary)


def true_parameters(seed: int, imperfections: Imperfections = Imperfections(), vehicle=None) -> dict:
    """The emulated bench's true plant parameters for ``seed``, without running it (SI units).

    What an identifier run on a bench log of that seed should find: the
    perturbed battery as RC branches (R_0 = r0_share R, R_1 = (1 - r0_share) R,
    R_2 = r2_share R of the drawn R(SOC, sign I) table, eq. (9)), capacity [A s],
    hysteresis [V], road load A [N], B [N/(m/s)], C [N/(m/s)^2], mass [kg], the
    fuel-map factor and the fuel meter's lag [s] and clock offset [s].  The
    bench runs in ``datasets/bench`` are seed 7 (scripts/make_bench_runs.py).
    """
    from hevval.emulate.sensors import DAQ_CLOCK_OFFSET, STREAMS
    from hevval.models.params import default_vehicle_dir, load_vehicle

    nominal = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle or default_vehicle_dir())
    rng = np.random.default_rng([seed, 0])
    truth, factors = (perturb_vehicle(nominal, rng, imperfections.tolerances) if imperfections.perturb
                      else (nominal, {}))
    b, rc, body = truth.battery, imperfections.battery, truth.body
    lag = next(s.lag for st in STREAMS for s in st.sensors if s.channel == "engine.fuel_rate")
    fuel_logger = next(st.logger for st in STREAMS for s in st.sensors if s.channel == "engine.fuel_rate")
    return {
        "factors": dict(factors),
        "battery": {"soc": b.soc.copy(), "capacity": b.capacity, "coulombic_efficiency": b.coulombic_efficiency,
                    "ocv": b.ocv.copy(),
                    "r0_charge": rc.r0_share * b.r_charge, "r0_discharge": rc.r0_share * b.r_discharge,
                    "r1_charge": rc.r1_share * b.r_charge, "r1_discharge": rc.r1_share * b.r_discharge,
                    "r2_charge": rc.r2_share * b.r_charge, "r2_discharge": rc.r2_share * b.r_discharge,
                    "tau1": rc.tau1, "tau2": rc.tau2,
                    "hysteresis_v": rc.hysteresis_v if imperfections.hysteresis else 0.0,
                    "rc": imperfections.rc_battery},
        "body": {"mass": body.mass, "road_load_a": body.road_load_a, "road_load_b": body.road_load_b,
                 "road_load_c": body.road_load_c},
        "fuel": {"map_factor": factors.get("fuel_map", 1.0),
                 "meter_lag": lag if imperfections.fuel_meter_lag else 0.0,
                 "clock_offset": DAQ_CLOCK_OFFSET if (imperfections.clock_offset and fuel_logger == "daq") else 0.0},
    }
