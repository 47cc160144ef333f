"""Canonical channel names: the one vocabulary every reader maps onto.

Each channel has an SI unit, a *kind* and a description.  The kind decides how
the channel is put on a common time base (:meth:`hevval.core.run.Run.from_signals`):
``continuous`` channels are linearly interpolated, ``discrete`` ones (gears,
states, modes) hold their previous value.

Sign conventions (the paper's):

* ``battery.current`` is positive when the battery is **charging**, as in the
  SOC integral of eq. (11); a discharging battery has negative current.
* torques are positive when they drive the vehicle forward; motor torque is
  negative when it regenerates.
* ``vehicle.brake_torque`` is the mechanical brake torque at the wheels, a
  positive magnitude that opposes motion.

The README's channel table is generated from :data:`CHANNELS`
(``python -m hevval.core.channels``).
"""

from __future__ import annotations

from dataclasses import dataclass

CONTINUOUS = "continuous"
DISCRETE = "discrete"


@dataclass(frozen=True)
class Channel:
    name: str
    unit: str  # SI unit, "1" for dimensionless
    kind: str  # CONTINUOUS or DISCRETE
    description: str


_TABLE = [
    # engine
    ("engine.throttle_cmd", "1", CONTINUOUS, "throttle command from the HCU, 0..1 of full-load torque"),
    ("engine.throttle", "1", CONTINUOUS, "actual throttle, 0..1 of full-load torque"),
    ("engine.speed", "rad/s", CONTINUOUS, "crankshaft speed"),
    ("engine.torque", "N m", CONTINUOUS, "engine output torque (negative when motoring)"),
    ("engine.fuel_rate", "kg/s", CONTINUOUS, "fuel mass flow"),
    ("engine.mode", "1", DISCRETE, "engine control mode: 0 off/idle control, 1 throttle, 2 speed control"),
    ("engine.speed_cmd", "rad/s", CONTINUOUS, "speed set point in speed-control mode"),
    # motor
    ("motor.torque_cmd", "N m", CONTINUOUS, "motor torque command (negative = regenerating)"),
    ("motor.torque", "N m", CONTINUOUS, "motor shaft torque (negative = regenerating)"),
    ("motor.speed", "rad/s", CONTINUOUS, "motor shaft speed (= gearbox input shaft)"),
    ("motor.electric_power", "W", CONTINUOUS, "electric power drawn by the inverter (negative = generating)"),
    # battery
    ("battery.current", "A", CONTINUOUS, "pack current, positive = charging (eq. 11)"),
    ("battery.voltage", "V", CONTINUOUS, "pack terminal voltage"),
    ("battery.soc", "1", CONTINUOUS, "state of charge, 0..1"),
    ("battery.power", "W", CONTINUOUS, "terminal power, positive = charging"),
    # clutch
    ("clutch.position_cmd", "rad", CONTINUOUS, "clutch actuator position command"),
    ("clutch.position", "rad", CONTINUOUS, "clutch actuator position (rad of actuator travel)"),
    ("clutch.speed", "rad/s", CONTINUOUS, "driven-plate speed"),
    ("clutch.state", "1", DISCRETE, "0 open, 1 slip, 2 lock"),
    ("clutch.torque", "N m", CONTINUOUS, "torque transmitted by the clutch"),
    # AMT
    ("amt.gear_cmd", "1", DISCRETE, "commanded gear, 0 = neutral"),
    ("amt.gear", "1", DISCRETE, "engaged gear, 0 = neutral"),
    ("amt.state", "1", DISCRETE, "0 engaged, 1 neutral, 2 speed testing"),
    ("amt.input_speed", "rad/s", CONTINUOUS, "gearbox input shaft speed"),
    ("amt.output_speed", "rad/s", CONTINUOUS, "gearbox output shaft speed"),
    ("amt.output_torque", "N m", CONTINUOUS, "gearbox output shaft torque"),
    # vehicle and driver
    ("vehicle.speed", "m/s", CONTINUOUS, "longitudinal vehicle speed"),
    ("vehicle.brake_torque", "N m", CONTINUOUS, "mechanical brake torque at the wheels (magnitude)"),
    ("vehicle.distance", "m", CONTINUOUS, "distance travelled"),
    ("vehicle.acceleration", "m/s^2", CONTINUOUS, "longitudinal acceleration"),
    ("driver.accel_pedal", "1", CONTINUOUS, "accelerator pedal, 0..1"),
    ("driver.brake_pedal", "1", CONTINUOUS, "brake pedal, 0..1"),
    ("cycle.speed_ref", "m/s", CONTINUOUS, "drive-cycle reference speed"),
    # hybrid control unit internals (simulation)
    ("hcu.demand_torque", "N m", CONTINUOUS, "driver demand torque at the gearbox input"),
    ("hcu.engine_torque_target", "N m", CONTINUOUS, "energy-management engine torque set point"),
    ("hcu.motor_torque_target", "N m", CONTINUOUS, "energy-management motor torque set point"),
    ("hcu.mode", "1", DISCRETE, "0 EV, 1 HEV, 2 regenerative braking, 3 engine only"),
    ("hcu.mu", "1", CONTINUOUS, "ECMS equivalence factor"),
    ("hcu.shift_phase", "1", DISCRETE, "gearshift phase: 0 none, 1 A, 2 B, 3 C"),
    ("hcu.clutch_phase", "1", DISCRETE, "clutch engagement phase: 0 none, 1 A, 2 B, 3 C"),
]

CHANNELS: dict[str, Channel] = {n: Channel(n, u, k, d) for n, u, k, d in _TABLE}

#: the MCAP topics of the native layout, one per subsystem
TOPICS = ("engine", "motor", "battery", "clutch", "amt", "vehicle", "driver", "cycle", "hcu")

_DISCRETE_SUFFIXES = ("state", "gear", "gear_cmd", "mode", "phase", "shift_phase", "clutch_phase")


def kind_of(name: str) -> str:
    """Kind of ``name``; channels outside the table are discrete when their
    last part names a state, gear, mode or phase, continuous otherwise."""
    ch = CHANNELS.get(name)
    if ch is not None:
        return ch.kind
    last = name.rsplit(".", 1)[-1]
    return DISCRETE if last.endswith(_DISCRETE_SUFFIXES) else CONTINUOUS


def unit_of(name: str) -> str | None:
    ch = CHANNELS.get(name)
    return None if ch is None else ch.unit


def markdown_table() -> str:
    rows = ["| channel | unit | kind | description |", "|---|---|---|---|"]
    rows += [f"| `{c.name}` | {c.unit} | {c.kind} | {c.description} |" for c in CHANNELS.values()]
    return "\n".join(rows)


if __name__ == "__main__":  # pragma: no cover
    print(markdown_table())
