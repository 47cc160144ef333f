"""Build the battery-only vehicle directory of the MOTIVES-LAB BEV from its HWFET dyno log.

    python scripts/build_motives_bev.py [--capacity-ah 150] [--soc-at-start 0.80] [--out DIR]

Writes ``vehicle.toml`` and ``battery_pack.csv`` of ``datasets/vehicles/motives_bev``
(a partial vehicle: only ``[battery]``, enough for ``hevval validate --checks
battery_voltage``).  Everything is fitted on ``07_HWYFET_1`` only, so the NYCC run
stays a held-out test.  The R-int model is the paper's eq. (8),
V_b = V_oc(SOC) + R(SOC, sign I) I, with I [A, + charging]:

1. charge/discharge resistance: least squares of the 1 s voltage differences on
   the 1 s differences of the charging and the discharging current,
   dV = R_chg d(max(I, 0)) + R_dis d(min(I, 0)): the pulse (DC) resistance
   dV/dI at 1 s, in which the slowly moving OCV cancels;
2. open-circuit voltage: least squares of V - R I on [1, Q] with Q the charge
   counted from the start of the log [A h] (eq. (11) with eta_c = 1): a line
   V_oc = a + k Q over the 4.8 A h the log covers;
3. SOC axis: Q / capacity from the SOC at the log's start.  Neither the capacity
   nor the absolute SOC is in the logs or in the lab's README (there is no SOC
   channel and no full charge or discharge), so both are stated assumptions:
   150 A h (57 kW h at 383 V, typical of a 1.9 t BEV) and SOC 0.80 at the HWFET
   start.  With a linear V_oc(Q), the battery_voltage check with ``--soc0 ocv`` does
   not depend on either (tests/test_motives_bev.py shows it).

Printed: the fitted figures and their scatter over the lags 0.25..5 s.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "datasets" / "realdata" / "motives_bev"
OUT = ROOT / "datasets" / "vehicles" / "motives_bev"
LAG_S = 1.0  # the pulse-resistance time
SOC_BELOW, SOC_ABOVE, SOC_STEP = 0.20, 0.05, 0.05  # table span around the HWFET start


def read(name: str):
    from hevval import ingest
    run = ingest.read(DATA / f"{name}.csv.gz", mapping=DATA / "mapping.toml", rate=20.0)
    return run.t, run["battery.current"], run["battery.voltage"]


def pulse_resistance(i: np.ndarray, v: np.ndarray, lag: int) -> tuple[float, float]:
    """(R_dis, R_chg) [ohm] from differences over ``lag`` samples (step 1)."""
    d = lambda x: x[lag:] - x[:-lag]  # noqa: E731
    x = np.column_stack([d(np.minimum(i, 0.0)), d(np.maximum(i, 0.0))])
    (r_dis, r_chg), *_ = np.linalg.lstsq(x, d(v), rcond=None)
    return float(r_dis), float(r_chg)


def charge_ah(t: np.ndarray, i: np.ndarray) -> np.ndarray:
    """Charge from the start [A h], trapezoidal like hevval.models.battery.soc_from_current."""
    return np.concatenate([[0.0], np.cumsum(0.5 * (i[1:] + i[:-1]) * np.diff(t))]) / 3600.0


def fit(t, i, v, lag_s: float = LAG_S) -> dict:
    lag = round(lag_s / (t[1] - t[0]))
    r_dis, r_chg = pulse_resistance(i, v, lag)
    q = charge_ah(t, i)
    ocv_obs = v - np.where(i > 0, r_chg, r_dis) * i
    (a, k), *_ = np.linalg.lstsq(np.column_stack([np.ones_like(q), q]), ocv_obs, rcond=None)
    return {"r_dis": r_dis, "r_chg": r_chg, "ocv0": float(a), "k_V_per_Ah": float(k), "q_min": float(q.min()),
            "q_max": float(q.max())}


def write(f: dict, capacity_ah: float, soc_start: float, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    soc = np.round(np.arange(soc_start - SOC_BELOW, soc_start + SOC_ABOVE + 1e-9, SOC_STEP), 6)
    ocv = f["ocv0"] + f["k_V_per_Ah"] * capacity_ah * (soc - soc_start)
    rows = ["soc,ocv_V,r_discharge_ohm,r_charge_ohm"]
    rows += [f"{s:.6g},{o:.6f},{f['r_dis']:.6f},{f['r_chg']:.6f}" for s, o in zip(soc, ocv)]
    (out / "battery_pack.csv").write_text("\n".join(rows) + "\n")
    (out / "vehicle.toml").write_text(f"""\
# MOTIVES-LAB battery-electric car on a chassis dynamometer (1919 kg; datasets/README.md).
# A partial vehicle: only [battery], enough for `hevval validate --checks battery_voltage`.
# Built by `python scripts/build_motives_bev.py` from the HWFET log only (07_HWYFET_1):
# R-int, eq. (8): 1 s pulse resistances and a linear OCV in charge, see the script.
name = "motives_bev"
description = "MOTIVES-LAB BEV pack, R-int fitted on its HWFET dyno run (battery only)"

[battery]
table = "battery_pack.csv"
capacity_Ah = {capacity_ah:g}               # ASSUMED: not in the logs or the lab's README (see the script)
# the SOC axis is anchored by assumption at SOC {soc_start:g} = the HWFET start ({f['ocv0']:.2f} V OCV)
""")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--capacity-ah", type=float, default=150.0)
    ap.add_argument("--soc-at-start", type=float, default=0.80)
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    t, i, v = read("07_HWYFET_1")
    f = fit(t, i, v)
    write(f, args.capacity_ah, args.soc_at_start, args.out)
    print(f"HWFET: R_dis {1e3 * f['r_dis']:.2f} mOhm, R_chg {1e3 * f['r_chg']:.2f} mOhm (1 s pulses); "
          f"OCV {f['ocv0']:.3f} V + {f['k_V_per_Ah']:.4f} V/Ah x Q over Q {f['q_min']:.2f}..{f['q_max']:.2f} Ah")
    for lag_s in (0.25, 0.5, 2.0, 5.0):
        g = fit(t, i, v, lag_s)
        print(f"  at {lag_s:g} s: R_dis {1e3 * g['r_dis']:.2f}, R_chg {1e3 * g['r_chg']:.2f} mOhm, "
              f"OCV slope {g['k_V_per_Ah']:.4f} V/Ah")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
