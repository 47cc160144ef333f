"""Build the reference bus vehicle directory from the shared component maps.

    python scripts/build_reference_bus.py [../shared/maps]

Writes ``datasets/vehicles/reference_bus/*.csv`` (``vehicle.toml`` is kept by
hand).  What each file is made of, and why, is in ``datasets/README.md``:

* engine: the 165 kW torque scaling (k = 165/175.091) of the VECTO generic
  175 kW 6.87 L diesel; the scattered fuel map is put on a regular grid by
  interpolating fuel rate linearly in torque along each measured speed line
  (fuel rate is close to linear in torque at fixed speed: the Willans line),
  fuel cut-off (0 kg/s) for negative torque;
* motor: the 58 kW PM motor (Menne et al., EVS-15) scaled to 40 kW
  (torque and power x 40/58.119), 4-quadrant electric power map;
* battery: the 93s Li-ion pack at 25 degC (11 Ah);
* clutch: an engineering estimate (no source): capacity 1.5 x engine peak torque.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

OUT = Path(__file__).resolve().parents[1] / "datasets" / "vehicles" / "reference_bus"


def engine(maps: Path) -> None:
    fl = pd.read_csv(maps / "engine_165kW_scaled_from_vecto175kW_full_load.csv")
    fl[["engine_speed_rpm", "max_torque_Nm", "motoring_torque_Nm"]].rename(
        columns={"engine_speed_rpm": "speed_rpm"}).to_csv(OUT / "engine_full_load.csv", index=False)
    fm = pd.read_csv(maps / "engine_165kW_scaled_from_vecto175kW_fuel_map.csv")
    torques = np.arange(-120.0, 940.0 + 1e-9, 10.0)
    rows = []
    slope = None
    for n, g in fm.groupby("engine_speed_rpm"):
        g = g[g.torque_Nm >= 0].sort_values("torque_Nm")
        tq, fuel = g.torque_Nm.to_numpy(), g.fuel_rate_g_per_s.to_numpy()
        if tq.size >= 2:
            slope = (fuel[-1] - fuel[-2]) / (tq[-1] - tq[-2])
        # else (the cut-off speed, measured at zero torque only): the neighbouring line's slope
        for t in torques:
            if t < 0:
                f = 0.0  # fuel cut-off while motoring
            elif t <= tq[-1]:
                f = float(np.interp(t, tq, fuel))
            else:  # beyond the last measured point: continue the Willans line
                f = float(fuel[-1] + slope * (t - tq[-1]))
            rows.append((int(n), t, round(f, 6)))
    pd.DataFrame(rows, columns=["speed_rpm", "torque_Nm", "fuel_rate_g_per_s"]).to_csv(
        OUT / "engine_fuel_map.csv", index=False)


def motor(maps: Path) -> None:
    lim = pd.read_csv(maps / "motor_advisor_pm58_torque_limits.csv")
    k = 40.0 / lim.max_power_kW.max()
    pd.DataFrame({"speed_rpm": lim.speed_rpm, "max_torque_Nm": (lim.max_motor_torque_Nm * k).round(3),
                  "min_torque_Nm": (lim.max_regen_torque_Nm * k).round(3)}).to_csv(
        OUT / "motor_torque_limits.csv", index=False)
    pm = pd.read_csv(maps / "motor_advisor_pm58_elec_power_map_4quadrant_derived.csv")
    pd.DataFrame({"speed_rpm": pm.speed_rpm, "torque_Nm": (pm.torque_Nm * k).round(4),
                  "electric_power_W": (pm.elec_power_W * k).round(2)}).to_csv(
        OUT / "motor_electric_power.csv", index=False)


def battery(maps: Path) -> None:
    b = pd.read_csv(maps / "battery_pack_93s_11Ah_25C_derived.csv")
    b.rename(columns={"voc_pack_V": "ocv_V", "r_dis_pack_ohm": "r_discharge_ohm",
                      "r_chg_pack_ohm": "r_charge_ohm"}).to_csv(OUT / "battery_pack.csv", index=False)


def clutch() -> None:
    x_touch, x_max, t_max = 0.15, 0.80, 1350.0
    x = np.linspace(0.0, x_max, 27)
    t = np.where(x > x_touch, t_max * np.clip((x - x_touch) / (x_max - x_touch), 0, 1) ** 1.5, 0.0)
    pd.DataFrame({"position_rad": x.round(6), "torque_Nm": t.round(3)}).to_csv(OUT / "clutch_torque.csv", index=False)


if __name__ == "__main__":
    maps = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).resolve().parents[2] / "shared" / "maps")
    OUT.mkdir(parents=True, exist_ok=True)
    engine(maps)
    motor(maps)
    battery(maps)
    clutch()
    print(f"wrote {OUT}")
