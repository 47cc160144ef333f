"""Quasi-static backward model of the bus for dynamic programming (issue 13).

Backward-facing: the cycle prescribes the vehicle speed, so over each cycle interval
[t_k, t_k+1] (the cycle's own sampling, 1 s for the shipped cycles) the mean speed
v = (v_k + v_k+1) / 2 and acceleration a = (v_k+1 - v_k) / dt fix the wheel force
F = M a + F_road(v), M = m + J_w / r^2 (27), and for gear g (K = i_g i_0 / r) the torque
the sources must give on the gearbox input shaft, as in the simulator's engaged solve
(:func:`hevval.sim.loop.solve_engaged`, eqs. (16), (23)-(27)):

    T_req = F / (K E) + (J_in + J_m) K a,   E = eta_g eta_0 (F >= 0) or 1 / (eta_g eta_0) (F < 0),

at the input-shaft speed w_in = K v.  Controls, per gear the vehicle speed admits
(w_in <= the engine's maximum speed):

* EV: T_m = T_req (within the motor's envelope (4)), clutch open, engine idling
  (fuel at (w_idle, 0), as the paper's bus keeps the engine running);
* HEV, ``n_splits`` motor torques T_m = f T_m,max(w) (f > 0) or f |T_m,min(w)| (f < 0),
  f on linspace(-1, 1, n_splits) (f = 0: engine only), engine torque
  T_e = T_req - T_m + J_e K a in [0, T_e,max(w_e)] (2); below idle speed the clutch slips
  (launch): w_e = w_idle and T_e = T_req - T_m;
* braking (T_req <= 0): the EV slot regenerates max(T_req, T_m,min), the split slots
  f <= 0 regenerate max(T_req, f |T_m,min|), the mechanical brake takes the rest.

Fuel from the fuel map (3), electric power from the motor's power map (6)-(7) plus the
auxiliaries; the battery (8)-(11) with its SOC and voltage limits is applied by the DP
(:mod:`hevval.ems.dp`), whose state is the SOC.

What the backward model leaves out (the closed-loop simulator has them): gearshift
transients (torque ramps, synchronisation, the torque interruption and the catch-up
after it), clutch engagement phases other than the launch slip, actuator lags (5), (12),
the driver's tracking error, the anti-jerk and acceleration limits, the HCU's braking
rules (coasting regeneration, no regeneration during shifts), the EV/HEV mode dwell,
the engine's inertia during slip, and shaft compliance.  Where the cycle asks more than
the powertrain can give in every gear, the demand is capped at the largest (the steps
are counted in ``capped_steps``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hevval.models import engine as eng
from hevval.models import motor as mot
from hevval.models.params import Vehicle
from hevval.sim.cycles import Cycle


@dataclass(frozen=True)
class ControlTable:
    """Every control of every step of a cycle: ``C = n_gears * (1 + n_splits)`` controls,
    control ``c`` is gear ``c // (1 + n_splits) + 1``, slot ``c % (1 + n_splits)`` (0 = EV)."""

    dt: float  # [s]
    v: np.ndarray  # mean speed of each step [m/s], shape (N,)
    fuel: np.ndarray  # fuel mass over the step [kg], inf where the control is not admissible, (N, C)
    p_el: np.ndarray  # electric power drawn from the bus, motor + auxiliaries [W], (N, C)
    t_m: np.ndarray  # motor torque [N m], (N, C)
    t_e: np.ndarray  # engine torque [N m] (0 with the clutch open), (N, C)
    w_e: np.ndarray  # engine speed [rad/s], (N, C)
    w_in: np.ndarray  # input-shaft speed [rad/s], (N, C)
    n_gears: int
    n_splits: int
    capped_steps: int
    distance_m: float

    @property
    def n_steps(self) -> int:
        return self.fuel.shape[0]

    def gear_of(self, c):
        return np.asarray(c) // (1 + self.n_splits) + 1

    def is_ev(self, c):
        return np.asarray(c) % (1 + self.n_splits) == 0


def step_demand(cyc: Cycle, veh: Vehicle):
    """Mean speed [m/s], acceleration [m/s^2], step [s] and wheel force F = M a + F_road [N] per interval."""
    dts = np.diff(cyc.t)
    if not np.allclose(dts, dts[0]):
        raise ValueError("the backward model needs a cycle on a uniform time grid")
    dt = float(dts[0])
    v = 0.5 * (cyc.v[1:] + cyc.v[:-1])
    a = np.diff(cyc.v) / dt
    b = veh.body
    m_eff = b.mass + b.wheel_inertia / b.wheel_radius ** 2
    f_rl = np.where(v > 0, b.road_load_a + b.road_load_b * v + b.road_load_c * v * v, 0.0)
    return v, a, dt, m_eff * a + f_rl


def control_table(cyc: Cycle, veh: Vehicle, n_splits: int = 41, gears=None) -> ControlTable:
    """The admissible controls of every step of ``cyc`` (see the module docstring).

    ``gears``: the gears (1-based) the DP may use, default all; others are inadmissible."""
    e, m, am, b = veh.engine, veh.motor, veh.amt, veh.body
    v, a, dt, f_w = step_demand(cyc, veh)
    n, ng, ns = v.size, am.n_gears, int(n_splits)
    if ns < 1:
        raise ValueError("n_splits must be >= 1")
    gears = set(range(1, ng + 1)) if gears is None else set(int(g) for g in gears)
    f = np.linspace(-1.0, 1.0, ns) if ns > 1 else np.zeros(1)
    ncs = 1 + ns
    shape = (n, ng * ncs)
    fuel, p_el, t_m, t_e, w_e, w_in = (np.full(shape, np.nan) for _ in range(6))
    mf_idle = float(eng.fuel_rate(0.0, e.idle_speed, e))
    moving = (v > 1e-6) | (np.abs(a) > 1e-9)
    t_req_all, w_all, ok_all, tmax_all = [], [], [], []
    for gi in range(ng):
        kk = am.ratios[gi] * b.final_drive_ratio / b.wheel_radius
        eta = am.efficiencies[gi] * b.final_drive_efficiency
        efac = np.where(f_w >= 0.0, eta, 1.0 / eta)
        w = kk * v
        t_req = f_w / (kk * efac) + (am.input_inertia + m.inertia) * kk * a
        lo, hi = mot.torque_limits(w, m)
        we = np.maximum(w, e.idle_speed)
        locked = w >= e.idle_speed
        t_inertia_e = np.where(locked, e.inertia * kk * a, 0.0)
        t_emax = e.full_load(np.minimum(we, e.max_speed))
        ok = (w <= e.max_speed + 1e-9) & ((gi + 1) in gears)
        t_req_all.append(t_req)
        w_all.append((w, lo, hi, we, t_inertia_e, t_emax))
        ok_all.append(ok)
        tmax_all.append(np.where(ok, t_emax + hi - t_inertia_e, -np.inf))
    # where no gear can give the demand, cap the wheel force at what the strongest gear gives
    j_sh = am.input_inertia + m.inertia
    kks = am.ratios * b.final_drive_ratio / b.wheel_radius
    etas = am.efficiencies * b.final_drive_efficiency
    f_cap = np.max([(tmax_all[g] - j_sh * kks[g] * a) * kks[g] * etas[g] for g in range(ng)], axis=0)
    too_much = np.all([(t_req_all[g] > tmax_all[g]) for g in range(ng)], axis=0) & (f_w > 0)
    capped = int(np.sum(too_much & moving))
    for gi in range(ng):
        kk = am.ratios[gi] * b.final_drive_ratio / b.wheel_radius
        eta = am.efficiencies[gi] * b.final_drive_efficiency
        w, lo, hi, we, t_in_e, t_emax = w_all[gi]
        t_req = t_req_all[gi]
        t_req = np.where(too_much, f_cap / (kk * eta) + j_sh * kk * a, t_req)
        ok = ok_all[gi] & moving
        c0 = gi * ncs
        driving = t_req > 0.0
        # EV slot
        tm_ev = np.where(driving, t_req, np.maximum(t_req, lo))
        ev_ok = ok & (tm_ev <= hi + 1e-9)
        _fill(fuel, p_el, t_m, t_e, w_e, w_in, c0, ev_ok, mf_idle * dt * np.ones(n), tm_ev, 0.0,
              e.idle_speed, w, m, b)
        # split slots
        for j, fj in enumerate(f):
            tm = np.where(fj >= 0, fj * hi, -fj * lo)
            if driving.any():
                te = t_req - tm + t_in_e
                hev_ok = ok & driving & (te >= -1e-9) & (te <= t_emax + 1e-6)
            else:
                te = np.zeros(n)
                hev_ok = np.zeros(n, bool)
            te = np.clip(te, 0.0, None)
            # braking: regenerate up to f |T_m,min| (f <= 0 only), the brake takes the rest
            tm_b = np.maximum(t_req, tm)
            brk_ok = ok & ~driving & (fj <= 0)
            tm_all = np.where(driving, tm, tm_b)
            te_all = np.where(driving, te, 0.0)
            we_all = np.where(driving, we, e.idle_speed)
            mf = np.where(driving, np.asarray(eng.fuel_rate(te, we, e)), mf_idle) * dt
            _fill(fuel, p_el, t_m, t_e, w_e, w_in, c0 + 1 + j, hev_ok | brk_ok, mf, tm_all, te_all, we_all, w, m, b)
    # standstill: one control (gear 1, EV, engine idling, no torque)
    still = ~moving
    fuel[still, :] = np.inf
    fuel[still, 0] = mf_idle * dt
    t_m[still, 0], t_e[still, 0], w_e[still, 0], w_in[still, 0] = 0.0, 0.0, e.idle_speed, 0.0
    p_el[still, 0] = float(mot.electric_power(0.0, 0.0, m)) + veh.battery.aux_power
    p_el = p_el + np.where(np.isfinite(fuel) & ~still[:, None], veh.battery.aux_power, 0.0)
    return ControlTable(dt, v, fuel, np.nan_to_num(p_el), np.nan_to_num(t_m), np.nan_to_num(t_e),
                        np.nan_to_num(w_e), np.nan_to_num(w_in), ng, ns, capped, cyc.distance)


def _fill(fuel, p_el, t_m, t_e, w_e, w_in, c, ok, mf, tm, te, we, w, m, b) -> None:
    """Write control ``c`` of every step: admissible where ``ok``, else fuel = inf."""
    n = ok.shape[0]
    tm = np.broadcast_to(np.asarray(tm, float), (n,))
    fuel[:, c] = np.where(ok, np.broadcast_to(mf, (n,)), np.inf)
    p_el[:, c] = np.asarray(mot.electric_power(tm, w, m))
    t_m[:, c] = tm
    t_e[:, c] = np.broadcast_to(np.asarray(te, float), (n,))
    w_e[:, c] = np.broadcast_to(np.asarray(we, float), (n,))
    w_in[:, c] = w
