"""Make the sample bench run ``datasets/bench/sample.{mcap,csv}``.

    python scripts/make_sample.py

A *backward-facing* synthetic run of the reference bus over the CTCBC cycle at
20 Hz: the speed trace fixes the wheel torque, a speed-based gear choice and a
simple rule (electric launch and creep below 15 km/h or for small demands,
engine above; regeneration first, then the mechanical brake) split it between
engine and motor, and hevval's own subsystem models give every other channel.
Gaussian sensor noise (seeded) is added.  It exists so that the README's main
command works on a fresh clone; because it is made with the models it
validates, it fits well by construction -- the emulated bench runs of
``hevval emulate`` are the realistic data.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hevval import ingest  # noqa: E402
from hevval.models import amt, battery, clutch, engine, motor, vehicle  # noqa: E402
from hevval.models.params import RPM, default_vehicle_dir, load_vehicle  # noqa: E402
from hevval.run import Run, RunMeta  # noqa: E402
from hevval.signal import derivative, lowpass  # noqa: E402

RATE = 20.0
SEED = 2


def make(cycle_csv: Path = ROOT / "datasets" / "cycles" / "ctcbc.csv") -> Run:
    import pandas as pd

    v_ = load_vehicle(default_vehicle_dir())
    cyc = pd.read_csv(cycle_csv)
    t = np.arange(0, cyc.time_s.iloc[-1] + 1e-9, 1 / RATE)
    v_ref = np.interp(t, cyc.time_s, cyc.speed_kmh / 3.6)
    v = np.maximum(lowpass(v_ref, RATE, 0.3), 0.0)
    a = derivative(v, RATE)
    body = v_.body
    # gear: lowest gear that keeps the input shaft below 1500 rpm
    w_wheel = v / body.wheel_radius
    gear = np.ones(t.size, dtype=int)
    for g in range(1, v_.amt.n_gears):
        gear = np.where(w_wheel * body.final_drive_ratio * v_.amt.ratios[g - 1] > 1500 * RPM, g + 1, gear)
    gear = np.where(v < 0.05, 1, gear)
    w_in = w_wheel * body.final_drive_ratio * amt.ratio(gear, v_.amt)
    force = body.mass * vehicle.rotating_mass_factor(body) * a + vehicle.road_load(v, body)
    t_wheel = force * body.wheel_radius
    t_out = np.where(t_wheel >= 0, t_wheel / (body.final_drive_ratio * body.final_drive_efficiency),
                     t_wheel * body.final_drive_efficiency / body.final_drive_ratio)
    idx = gear - 1
    eta, ig = v_.amt.efficiencies[idx], v_.amt.ratios[idx]
    alpha_in = derivative(w_in, RATE)
    t_in = np.where(t_out >= 0, t_out / (ig * eta), t_out * eta / ig)
    t_min, t_max = motor.torque_limits(w_in, v_.motor)
    ev = (v < 15 / 3.6) | (t_in < 0.6 * t_max)
    j_ev = v_.amt.input_inertia + v_.motor.inertia
    t_in_ev = t_in + j_ev * alpha_in
    t_m = np.where(ev, np.clip(t_in_ev, t_min, t_max), np.clip(0.15 * t_in, 0, t_max))
    # braking beyond the regeneration limit goes to the mechanical brake
    short = np.where(ev & (t_in_ev < t_min), (t_in_ev - t_min) * ig * eta, 0.0)  # output-shaft torque not regenerated
    t_brake = -short * body.final_drive_ratio * body.final_drive_efficiency
    locked = ~ev
    w_e = np.where(locked, np.maximum(w_in, v_.engine.idle_speed), v_.engine.idle_speed)
    alpha_e = derivative(w_e, RATE)
    j_hev = v_.engine.inertia + j_ev
    t_e_req = np.where(locked, t_in + j_hev * alpha_in - t_m, 0.0)
    throttle = engine.throttle_for_torque(t_e_req, w_e, v_.engine)
    t_e = engine.torque(throttle, w_e, v_.engine)
    position = np.where(locked, v_.clutch.position_max, 0.0)
    demand = t_e - v_.engine.inertia * alpha_e
    t_c, state = clutch.transmitted_torque(demand, position, v_.clutch)
    t_in_real = t_c + t_m - np.where(state == clutch.LOCK, j_ev * alpha_e, j_ev * alpha_in)
    t_out_real = amt.output_torque(t_in_real, gear, v_.amt)
    fuel = engine.fuel_rate(t_e, w_e, v_.engine)
    p_el = motor.electric_power(t_m, w_in, v_.motor) + v_.battery.aux_power
    soc = np.empty(t.size)
    soc[0] = 0.6
    i_b = np.empty(t.size)
    for k in range(t.size):  # current from power needs the SOC of the same step, eq. (10)-(11)
        i_b[k] = battery.current_from_power(-p_el[k], soc[k], v_.battery)
        if k + 1 < t.size:
            soc[k + 1] = soc[k] + (v_.battery.coulombic_efficiency * i_b[k] if i_b[k] > 0 else i_b[k]) / RATE / v_.battery.capacity
    v_b = battery.terminal_voltage(i_b, soc, v_.battery)
    v_sim = vehicle.speed_from_output_torque(t, t_out_real, t_brake, v[0], body)

    rng = np.random.default_rng(SEED)

    def noisy(x, sd):
        return x + rng.normal(0.0, sd, x.size)

    data = {
        "cycle.speed_ref": v_ref, "vehicle.speed": noisy(v_sim, 0.03), "vehicle.brake_torque": t_brake,
        "engine.throttle": throttle, "engine.throttle_cmd": throttle, "engine.speed": noisy(w_e, 0.5),
        "engine.torque": t_e, "engine.fuel_rate": noisy(fuel, 2e-5), "engine.mode": np.where(locked, 1, 0),
        "motor.torque": noisy(t_m, 1.0), "motor.torque_cmd": t_m, "motor.speed": noisy(w_in, 0.5),
        "battery.current": noisy(i_b, 0.3), "battery.voltage": noisy(v_b, 0.3), "battery.soc": soc,
        "clutch.position": position, "clutch.position_cmd": position, "clutch.state": state,
        "clutch.speed": w_in, "amt.gear": gear, "amt.gear_cmd": gear, "amt.state": np.zeros(t.size),
        "amt.input_speed": w_in, "amt.output_speed": w_wheel * body.final_drive_ratio,
        "amt.output_torque": noisy(t_out_real, 5.0),
        "driver.accel_pedal": np.clip(t_out / 4000, 0, 1), "driver.brake_pedal": np.clip(t_brake / 20000, 0, 1),
    }
    # 6 significant digits, as a bench logger's float formatting would give; keeps the CSV small
    data = {k: _significant(np.asarray(x, dtype=float), 6) for k, x in data.items()}
    return Run.from_arrays(t, data, meta=RunMeta(source="scripts/make_sample.py", start_time=1.7e9))


def _significant(x: np.ndarray, digits: int) -> np.ndarray:
    mag = np.floor(np.log10(np.where(x == 0, 1.0, np.abs(x))))
    scale = 10.0 ** (digits - 1 - mag)
    return np.round(x * scale) / scale


if __name__ == "__main__":
    run = make()
    out = ROOT / "datasets" / "bench"
    ingest.write(run, out / "sample.csv")
    if "hevval.ingest.mcap" in ingest.WRITERS.values():
        try:
            ingest.write(run, out / "sample.mcap")
        except ModuleNotFoundError:
            print("MCAP writer not available; wrote CSV only")
    print(f"wrote {out}")
