"""Measurement chains of the emulated bench.

Two loggers record the bench, as on a real one:

* the **CAN logger** (logger ``"can"``) records what the ECUs broadcast --
  engine, motor, clutch/AMT controller, driver, HCU -- each message at its
  own period with timing jitter and occasional lost frames, at the CAN
  signal's resolution;
* the **bench DAQ** (logger ``"daq"``) samples the bench's own instruments at
  the paper's 20 Hz (10 Hz for the fuel meter)
  -- torque flange on the gearbox output, roller speed and brake torque of
  the dynamometer, battery power analyser, fuel flow meter -- on a steady
  clock, which runs with a constant offset from the CAN logger's.

A :class:`Stream` is one group of signals sampled together (one CAN message,
one DAQ channel group): its topic in the native layout, rate, logger and
per-field :class:`Sensor` (noise, resolution, offset, gain, lag).  Values are
taken from the true plant at the true sampling instants; the stamps are the
logger's clock.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hevval.core.channels import DISCRETE, kind_of
from hevval.emulate.driveline import firing_ripple
from hevval.emulate.truth import Imperfections


@dataclass(frozen=True)
class Sensor:
    """How one field is measured.  Units are those of the canonical channel (SI)."""

    channel: str
    noise: float = 0.0  # standard deviation of white noise
    resolution: float = 0.0  # quantisation step (CAN scaling or ADC step); 0: none
    offset: float = 0.0  # half-width of a constant offset drawn per run
    gain: float = 0.0  # half-width of a relative gain error drawn per run
    lag: float = 0.0  # first-order time constant of the instrument [s]


@dataclass(frozen=True)
class Stream:
    name: str
    topic: str
    rate: float  # [Hz]
    logger: str  # "can" or "daq"
    sensors: tuple[Sensor, ...]
    jitter: float = 0.0  # spread of the stamping latency (jitter), share of the period
    drop: float = 0.0  # probability that a sample (frame) is lost


RPM = 2 * np.pi / 60

#: complete-system rise time t10-90 of the bench's fuel flow meter [s]: the 1 s that 40 CFR 1065.205,
#: Table 1 recommends for the flow-rate instruments of an engine test cell (with 1 Hz means), met by a
#: Coriolis meter whose transmitter damping is a first-order filter ("the reported value reflects
#: 63 % of a change after the damping value", Micro Motion transmitter manuals)
FUEL_METER_RISE_TIME = 1.0
#: the meter's first-order time constant [s]: a first-order lag rises from 10 % to 90 % in tau ln 9
FUEL_METER_TAU = FUEL_METER_RISE_TIME / float(np.log(9.0))

#: the bench's measurement set; rates, resolutions and noise as such buses and instruments have
STREAMS: tuple[Stream, ...] = (
    Stream("EEC", "/engine", 50.0, "can", (
        Sensor("engine.speed", noise=0.3 * RPM, resolution=0.125 * RPM),
        Sensor("engine.torque", noise=2.0, resolution=1.0, gain=0.03),
        Sensor("engine.throttle", resolution=0.004),
        Sensor("engine.throttle_cmd", resolution=0.004),
        Sensor("engine.mode"),
    ), jitter=0.05, drop=0.002),
    Stream("FUEL", "/engine", 10.0, "daq", (
        # a fuel mass-flow meter: accurate in the mean, slow to respond (FUEL_METER_TAU)
        Sensor("engine.fuel_rate", noise=2e-5, resolution=1e-6, offset=1e-5, lag=FUEL_METER_TAU),
    )),
    Stream("MCU", "/motor", 50.0, "can", (
        Sensor("motor.torque", noise=1.0, resolution=0.5),
        Sensor("motor.torque_cmd", resolution=0.5),
        Sensor("motor.speed", noise=0.3 * RPM, resolution=0.5 * RPM),
    ), jitter=0.05, drop=0.002),
    Stream("POWER", "/battery", 20.0, "daq", (
        Sensor("battery.current", noise=0.15, resolution=0.01, offset=0.15, gain=0.003),
        Sensor("battery.voltage", noise=0.08, resolution=0.01, gain=0.001),
    )),
    Stream("BMS", "/battery", 10.0, "can", (
        Sensor("battery.soc", noise=0.0005, resolution=0.001),
    ), jitter=0.05, drop=0.002),
    Stream("TCU", "/clutch", 20.0, "can", (
        Sensor("clutch.position", noise=0.002, resolution=0.001, offset=0.005),
        Sensor("clutch.position_cmd", resolution=0.001),
        Sensor("clutch.state"),
        Sensor("clutch.speed", noise=0.3 * RPM, resolution=0.5 * RPM),
    ), jitter=0.05, drop=0.002),
    Stream("AMT", "/amt", 10.0, "can", (
        Sensor("amt.gear"), Sensor("amt.gear_cmd"), Sensor("amt.state"),
        Sensor("amt.input_speed", noise=0.3 * RPM, resolution=0.5 * RPM),
        Sensor("amt.output_speed", noise=0.2 * RPM, resolution=0.25 * RPM),
    ), jitter=0.05, drop=0.002),
    Stream("FLANGE", "/amt", 20.0, "daq", (
        Sensor("amt.output_torque", noise=6.0, resolution=0.5, offset=5.0, gain=0.005),
    )),
    Stream("DYNO", "/vehicle", 20.0, "daq", (
        Sensor("vehicle.speed", noise=0.001, resolution=0.0005),
        Sensor("vehicle.brake_torque", noise=10.0, resolution=1.0),
    )),
    Stream("DRIVER", "/driver", 10.0, "can", (
        Sensor("driver.accel_pedal", resolution=0.004), Sensor("driver.brake_pedal", resolution=0.004),
    ), jitter=0.05, drop=0.002),
    Stream("CYCLE", "/cycle", 10.0, "daq", (Sensor("cycle.speed_ref"),)),
    Stream("HCU", "/hcu", 10.0, "can", (
        Sensor("hcu.demand_torque", resolution=0.5), Sensor("hcu.engine_torque_target", resolution=0.5),
        Sensor("hcu.motor_torque_target", resolution=0.5), Sensor("hcu.mode"), Sensor("hcu.mu", resolution=0.001),
        Sensor("hcu.shift_phase"), Sensor("hcu.clutch_phase"),
    ), jitter=0.05, drop=0.002),
)

#: constant offset of the DAQ clock from the CAN logger's [s] (DAQ stamps = CAN time + offset)
DAQ_CLOCK_OFFSET = 0.15


@dataclass
class MeasuredStream:
    stream: Stream
    stamps: np.ndarray  # [s] on the stream's logger clock, from the log origin
    values: dict = field(default_factory=dict)  # channel -> array


def _lagged(t, x, tau: float) -> np.ndarray:
    from hevval.models.dynamics import first_order_lag

    dt = float(t[1] - t[0])
    return first_order_lag(x, dt, tau, initial=float(x[0]))


def measure(truth_run, rng: np.random.Generator, imp: Imperfections, streams=STREAMS,
            driveline=None) -> list[MeasuredStream]:
    """Sample the true run through every stream's measurement chain."""
    t = truth_run.t
    t_end = float(t[-1])
    out = []
    d = driveline or imp.driveline
    for s in streams:
        period = 1.0 / s.rate
        nominal = np.arange(0.0, t_end - period, period) + rng.uniform(0, period)  # logger not in phase
        # every random number is drawn whatever the switches say, so turning one effect
        # off leaves the others exactly as they were
        # an ECU samples on its own regular task clock; the logger stamps a frame when it
        # arrives, after a bus latency that varies from frame to frame (the jitter)
        latency = np.minimum(np.abs(rng.normal(0.0, s.jitter * period, nominal.size)), 0.4 * period)
        lost = rng.random(nominal.size) < s.drop
        true_t = np.clip(nominal, 0.0, t_end)
        stamp = true_t + (latency if imp.jitter else 0.0)
        if imp.drops:
            true_t, stamp = true_t[~lost], stamp[~lost]
        clock = DAQ_CLOCK_OFFSET if (imp.clock_offset and s.logger == "daq") else 0.0
        ms = MeasuredStream(s, np.round(stamp + clock, 6))
        for sen in s.sensors:
            gain = rng.uniform(-sen.gain, sen.gain)
            offset = rng.uniform(-sen.offset, sen.offset)
            noise = rng.normal(0.0, 1.0, true_t.size)
            if sen.channel not in truth_run:
                continue
            x = truth_run[sen.channel]
            if sen.lag and imp.fuel_meter_lag:
                x = _lagged(t, x, sen.lag)
            idx = np.clip(np.searchsorted(t, true_t, side="right") - 1, 0, t.size - 1)
            if kind_of(sen.channel) == DISCRETE:
                ms.values[sen.channel] = x[idx].astype(float)
                continue
            y = np.interp(true_t, t, x)
            if sen.channel == "amt.output_torque" and imp.ripple:
                theta = np.interp(true_t, t, truth_run["engine.crank_angle"])
                te = np.interp(true_t, t, truth_run["engine.torque"])
                transmitting = truth_run["clutch.state"][idx] > 0
                y = y + truth_run["amt.ratio_eff"][idx] * firing_ripple(theta, te, transmitting, d)
            if imp.offsets:
                y = y * (1.0 + gain) + offset
            if imp.noise:
                y = y + sen.noise * noise
            if imp.quantisation and sen.resolution:
                digits = int(np.ceil(-np.log10(sen.resolution))) + 1
                y = np.round(np.round(y / sen.resolution) * sen.resolution, max(digits, 0))
            else:
                y = _significant(y, 7)
            ms.values[sen.channel] = y
        out.append(ms)
    return out


def _significant(x: np.ndarray, digits: int) -> np.ndarray:
    """Round to ``digits`` significant digits, as a logger's float format would
    (magnitudes below 1e-12, numerical dust of the simulation, become 0)."""
    tiny = np.abs(x) < 1e-12
    mag = np.floor(np.log10(np.where(tiny, 1.0, np.abs(x))))
    scale = 10.0 ** (digits - 1 - mag)
    return np.where(tiny, 0.0, np.round(x * scale) / scale)
