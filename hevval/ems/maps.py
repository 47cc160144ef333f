"""The strategy maps of the paper's Figs. 7-9, as data (issue 13).

* Fig. 7: the regulated shift lines of ``vehicle.toml`` ``[shift]`` against the lines
  derived from T-ECMS (29): for each accelerator position p the T-ECMS gear choice is
  swept over vehicle speed with the demand p (T_e,max + T_m,max) of the gear it is in;
  the g -> g+1 upshift line is the lowest speed at which T-ECMS in gear g asks for a
  higher gear, the g+1 -> g downshift line the highest speed at which T-ECMS in gear g+1
  asks for a lower one (no gear hysteresis, at a given mu and SOC);
* Fig. 8: T*_dem(mu, w), the EV/HEV threshold of (30), at a few mu;
* Fig. 9: T*_m,HEV(mu, w), the HEV motor torque of (30), at a few mu.

Speeds: vehicle speed [m/s] and input-shaft speed [rad/s]; torques [N m] at the input shaft.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hevval.models.params import Vehicle


@dataclass
class ShiftLines:
    pedal: np.ndarray  # accelerator 0..1
    regulated_up: np.ndarray  # (n_gears - 1, n_pedal) vehicle speed [m/s] of the g -> g+1 upshift
    regulated_down: np.ndarray  # (n_gears - 1, n_pedal) of the g+1 -> g downshift
    ecms_up: np.ndarray  # nan where T-ECMS never upshifts in the speed range
    ecms_down: np.ndarray
    mu: float
    soc: float


def _battery_state(veh: Vehicle, soc: float):
    b = veh.battery
    voc = float(np.interp(soc, b.soc, b.ocv))
    rd = float(np.interp(soc, b.soc, b.r_discharge))
    rc = float(np.interp(soc, b.soc, b.r_charge))
    p_dis = max(min(b.voltage_min * (voc - b.voltage_min) / rd, 0.95 * voc * voc / (4 * rd)), 0.0)
    p_chg = max(b.voltage_max * (b.voltage_max - voc) / rc, 0.0)
    return voc, rd, rc, p_dis, p_chg


def t_ecms_choice(veh: Vehicle, t_dem: float, g_ref: int, v: float, mu: float, soc: float,
                  step: float = 10.0, gear_hyst: float = 0.0):
    """T-ECMS (29) at one operating point: (gear, hev, t_m [N m], H [W]); ``v`` [m/s]."""
    from hevval.sim.hcu.t_ecms import t_ecms_step

    e, m, a, body = veh.engine, veh.motor, veh.amt, veh.body
    w_out = v * body.final_drive_ratio / body.wheel_radius
    voc, rd, rc, pd, pc = _battery_state(veh, soc)
    return t_ecms_step(float(t_dem), int(g_ref), float(w_out), float(mu), voc, rd, rc,
                       veh.battery.coulombic_efficiency, pd, pc, veh.battery.aux_power, e.idle_speed, e.max_speed,
                       e.fuel_lhv, float(step), float(gear_hyst), _f(e.full_load.x), _f(e.full_load.y),
                       _f(e.fuel_map.x), _f(e.fuel_map.y), _f(e.fuel_map.z), _f(m.max_torque.x),
                       _f(m.max_torque.y), _f(m.min_torque.y), _f(m.power_map.x), _f(m.power_map.y),
                       _f(m.power_map.z), _f(a.ratios), _f(a.efficiencies), False)


def _f(x):
    return np.ascontiguousarray(x, dtype=np.float64)


def shift_lines(veh: Vehicle, mu: float = 2.6, soc: float = 0.6, pedal=None, dv: float = 0.25) -> ShiftLines:
    """Fig. 7 data (see the module docstring); ``dv`` [m/s] the speed sweep's resolution."""
    e, m, a, body = veh.engine, veh.motor, veh.amt, veh.body
    sh = veh.raw.get("shift", {})
    sh_p = np.asarray(sh.get("pedal", [0.0, 1.0]), float)
    up_rpm = np.asarray(sh.get("upshift_rpm", [1300.0, 1800.0]), float)
    dn_rpm = np.asarray(sh.get("downshift_rpm", [800.0, 1150.0]), float)
    pedal = np.linspace(0.1, 1.0, 10) if pedal is None else np.asarray(pedal, float)
    ng = a.n_gears
    k = a.ratios * body.final_drive_ratio / body.wheel_radius  # w_in = k v
    rpm = np.pi / 30.0
    reg_up = np.array([np.interp(pedal, sh_p, up_rpm) * rpm / k[g] for g in range(ng - 1)])
    reg_dn = np.array([np.interp(pedal, sh_p, dn_rpm) * rpm / k[g + 1] for g in range(ng - 1)])
    v_grid = np.arange(dv, e.max_speed / k[-1] + dv, dv)
    ec_up = np.full((ng - 1, pedal.size), np.nan)
    ec_dn = np.full((ng - 1, pedal.size), np.nan)

    def demand(g, v, p):
        w = k[g - 1] * v
        return p * (float(e.full_load(min(max(w, e.idle_speed), e.max_speed))) + float(m.max_torque(w)))

    for j, p in enumerate(pedal):
        for g in range(1, ng):
            for v in v_grid:  # upshift g -> higher
                if k[g - 1] * v > e.max_speed:
                    break
                if t_ecms_choice(veh, demand(g, v, p), g, v, mu, soc)[0] > g:
                    ec_up[g - 1, j] = v
                    break
            for v in v_grid[::-1]:  # downshift g+1 -> lower
                if k[g] * v > e.max_speed:
                    continue
                if t_ecms_choice(veh, demand(g + 1, v, p), g + 1, v, mu, soc)[0] < g + 1:
                    ec_dn[g - 1, j] = v
                    break
    return ShiftLines(pedal, reg_up, reg_dn, ec_up, ec_dn, mu, soc)


def split_tables(veh: Vehicle, mus=(2.0, 2.5, 3.0, 3.5)):
    """Figs. 8 and 9: (w [rad/s], {mu: T*_dem(w)}, {mu: T*_m,HEV(w)}) from the stored WL-ECMS tables."""
    from hevval.sim.hcu.ecms import load_tables

    tab = load_tables(veh)
    t_dem, t_mh = {}, {}
    for mu in mus:
        i = int(np.argmin(np.abs(tab.mu - mu)))
        t_dem[float(tab.mu[i])] = tab.t_dem_ev[i]
        t_mh[float(tab.mu[i])] = tab.t_m_hev[i]
    return tab.w, t_dem, t_mh
