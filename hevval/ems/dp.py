"""Dynamic programming over the backward model: the fuel optimum of a cycle (issue 13).

State: the battery SOC x on a uniform grid over [SOC_min, SOC_max]; controls: every
(gear, split) of :func:`hevval.ems.backward.control_table`; stage cost: fuel mass [kg].
The battery step is the simulator's (8)-(11): terminal power P_b = -P_el (+ charging),
current I = (-V_oc + sqrt(V_oc^2 + 4 R P_b)) / (2 R) (10) with R the charge or discharge
resistance (9) at x, x' = x + eta_c(I) I dt / Q (11) (eta_c on charging only); a control
is refused where the pack's power limits (voltage window, matched load) or the SOC window
would be left, as the HCU refuses it.

Final constraint: SOC_N in [SOC_0 - tol, SOC_0 + tol], handled with the boundary-line
method of Sundström and Guzzella's DPM (``BoundaryMethod = 'Line'``; Sundström, Ambühl,
Guzzella, "On implementation of dynamic programming for optimal control problems with
final state constraints", Oil & Gas Sci. Tech. 65 (2010) 91-102): backwards from the
final band, the lowest (highest) SOC from which the band can still be reached is found
by applying the control of largest (smallest) SOC gain, and the cost of following that
line is carried along.  The cost-to-go is then interpolated between the grid points
inside the lines and the lines themselves, so that the infinite cost of the unreachable
grid points never leaks into the interpolation and a band narrower than one grid cell
works.  The forward pass re-minimises at the exact SOC with the stored cost-to-go.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numba import njit

from hevval.ems.backward import ControlTable, control_table
from hevval.models.params import Vehicle

_INF = np.inf


@njit(cache=True, fastmath=False)
def _interp1(xs, ys, x):
    n = xs.shape[0]
    if x <= xs[0]:
        return ys[0]
    if x >= xs[n - 1]:
        return ys[n - 1]
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if xs[mid] <= x:
            lo = mid
        else:
            hi = mid
    return ys[lo] + (x - xs[lo]) / (xs[hi] - xs[lo]) * (ys[hi] - ys[lo])


@njit(cache=True)
def _battery(x, b_soc, b_ocv, b_rd, b_rc, v_min, v_max):
    """V_oc, R_dis, R_chg, discharge and charge power limits [W] at SOC x (the HCU's limits)."""
    voc = _interp1(b_soc, b_ocv, x)
    rd = _interp1(b_soc, b_rd, x)
    rc = _interp1(b_soc, b_rc, x)
    p_dis = min(v_min * (voc - v_min) / rd, 0.95 * voc * voc / (4.0 * rd))
    p_chg = v_max * (v_max - voc) / rc
    return voc, rd, rc, max(p_dis, 0.0), max(p_chg, 0.0)


@njit(cache=True)
def _dsoc(p_el, voc, rd, rc, p_dis, p_chg, eta_c, dt_q):
    """SOC change over the step drawing ``p_el`` [W] from the bus, or nan if beyond the limits."""
    p_b = -p_el
    if p_el > p_dis or p_b > p_chg:
        return np.nan
    r = rc if p_b > 0.0 else rd
    i = (-voc + np.sqrt(max(voc * voc + 4.0 * r * p_b, 0.0))) / (2.0 * r)
    if i > 0.0:
        i *= eta_c
    return i * dt_q


@njit(cache=True)
def _cost_to_go(xn, x0, dx, m, jn, lo, hi, j_lo, j_hi):
    """Cost-to-go at SOC ``xn`` between the grid (``jn``) and the boundary lines [lo, hi]."""
    if xn < lo - 1e-12 or xn > hi + 1e-12:
        return _INF
    xn = min(max(xn, lo), hi)
    if hi - lo < 1e-15:
        return j_lo
    k = int(np.floor((xn - x0) / dx))
    k = min(max(k, 0), m - 2)
    xa, ja = x0 + k * dx, jn[k]
    xb, jb = x0 + (k + 1) * dx, jn[k + 1]
    if xa < lo or not np.isfinite(ja):
        xa, ja = lo, j_lo
    if xb > hi or not np.isfinite(jb):
        xb, jb = hi, j_hi
    if xb - xa < 1e-15:
        return ja
    f = (xn - xa) / (xb - xa)
    return ja + f * (jb - ja)


@njit(cache=True)
def _boundary(fuel, p_el, soc_lo, soc_hi, f_lo, f_hi, b_soc, b_ocv, b_rd, b_rc, v_min, v_max, eta_c, dt_q,
              lo, hi, j_lo, j_hi):
    """Boundary lines [lo, hi] and their costs, backwards from the final band [f_lo, f_hi]."""
    n, nc = fuel.shape
    lo[n], hi[n], j_lo[n], j_hi[n] = f_lo, f_hi, 0.0, 0.0
    for k in range(n - 1, -1, -1):
        for side in range(2):
            target = lo[k + 1] if side == 0 else hi[k + 1]
            x = target
            best_c = -1
            for _it in range(4):
                voc, rd, rc, pd, pc = _battery(x, b_soc, b_ocv, b_rd, b_rc, v_min, v_max)
                best = -_INF if side == 0 else _INF
                best_c = -1
                for c in range(nc):
                    if not np.isfinite(fuel[k, c]):
                        continue
                    d = _dsoc(p_el[k, c], voc, rd, rc, pd, pc, eta_c, dt_q)
                    if np.isnan(d):
                        continue
                    if (side == 0 and d > best) or (side == 1 and d < best):
                        best, best_c = d, c
                if best_c < 0:
                    break
                x = target - best
            if best_c < 0:  # no admissible control: the band cannot be reached (caught by the caller)
                x = target
                jc = _INF
            else:
                jc = fuel[k, best_c] + (j_lo[k + 1] if side == 0 else j_hi[k + 1])
            if side == 0:
                if x <= soc_lo:  # the line leaves the grid: no constraint below
                    x, jc = soc_lo - 1.0, _INF
                lo[k], j_lo[k] = x, jc
            else:
                if x >= soc_hi:
                    x, jc = soc_hi + 1.0, _INF
                hi[k], j_hi[k] = x, jc


@njit(cache=True)
def _backward(fuel, p_el, x0, dx, m, b_soc, b_ocv, b_rd, b_rc, v_min, v_max, eta_c, dt_q, lo, hi, j_lo, j_hi, J):
    """Cost-to-go J[k, i] [kg] on the grid, backwards from J[N] (the final band)."""
    n, nc = fuel.shape
    for i in range(m):
        J[n, i] = _INF
        xi = x0 + i * dx
        if lo[n] - 1e-12 <= xi <= hi[n] + 1e-12:
            J[n, i] = 0.0
    for k in range(n - 1, -1, -1):
        jn = J[k + 1]
        for i in range(m):
            xi = x0 + i * dx
            J[k, i] = _INF
            if xi < lo[k] - 1e-12 or xi > hi[k] + 1e-12:
                continue
            voc, rd, rc, pd, pc = _battery(xi, b_soc, b_ocv, b_rd, b_rc, v_min, v_max)
            best = _INF
            for c in range(nc):
                fc = fuel[k, c]
                if not np.isfinite(fc):
                    continue
                d = _dsoc(p_el[k, c], voc, rd, rc, pd, pc, eta_c, dt_q)
                if np.isnan(d):
                    continue
                cost = fc + _cost_to_go(xi + d, x0, dx, m, jn, lo[k + 1], hi[k + 1], j_lo[k + 1], j_hi[k + 1])
                if cost < best:
                    best = cost
            J[k, i] = best


@njit(cache=True)
def _forward(soc0, fuel, p_el, x0, dx, m, b_soc, b_ocv, b_rd, b_rc, v_min, v_max, eta_c, dt_q,
             lo, hi, j_lo, j_hi, J, soc, ctrl):
    n, nc = fuel.shape
    x = soc0
    soc[0] = x
    for k in range(n):
        voc, rd, rc, pd, pc = _battery(x, b_soc, b_ocv, b_rd, b_rc, v_min, v_max)
        best, best_c, best_d = _INF, -1, 0.0
        for c in range(nc):
            fc = fuel[k, c]
            if not np.isfinite(fc):
                continue
            d = _dsoc(p_el[k, c], voc, rd, rc, pd, pc, eta_c, dt_q)
            if np.isnan(d):
                continue
            cost = fc + _cost_to_go(x + d, x0, dx, m, J[k + 1], lo[k + 1], hi[k + 1], j_lo[k + 1], j_hi[k + 1])
            if cost < best:
                best, best_c, best_d = cost, c, d
        if best_c < 0:
            return k
        ctrl[k] = best_c
        x += best_d
        soc[k + 1] = x
    return n


@dataclass
class DPResult:
    """The DP optimum of a cycle: fuel [kg], SOC trajectory, chosen controls, grid and time."""

    cycle: str
    fuel_kg: float
    fuel_l_per_100km: float
    distance_m: float
    soc: np.ndarray  # (N + 1,) [-]
    control: np.ndarray  # (N,) control index into the table
    gear: np.ndarray  # (N,)
    ev: np.ndarray  # (N,) bool, clutch open
    t_m: np.ndarray  # [N m]
    t_e: np.ndarray  # [N m]
    w_e: np.ndarray  # [rad/s]
    w_in: np.ndarray  # [rad/s]
    v: np.ndarray  # mean step speed [m/s]
    fuel_step: np.ndarray  # fuel of each step [kg]
    dt: float
    soc_points: int
    n_gears: int
    n_splits: int
    final_band: tuple[float, float]
    time_s: float
    capped_steps: int

    @property
    def delta_soc(self) -> float:
        return float(self.soc[-1] - self.soc[0])

    def trajectory(self) -> dict[str, np.ndarray]:
        """Per-step columns in SI units (time at the start of each step)."""
        n = self.control.size
        return {"time_s": np.arange(n) * self.dt, "speed_mps": self.v, "soc": self.soc[:-1],
                "soc_next": self.soc[1:], "gear": self.gear.astype(np.int64), "ev": self.ev,
                "motor_torque_Nm": self.t_m, "engine_torque_Nm": self.t_e,
                "engine_speed_radps": self.w_e, "input_speed_radps": self.w_in}


def solve(table: ControlTable, veh: Vehicle, soc0: float = 0.6, soc_points: int = 301,
          final_tol: float = 5e-4, cycle_name: str = "") -> DPResult:
    """The fuel optimum over ``table`` from ``soc0`` back to ``soc0 +- final_tol``.

    Raises ``ValueError`` when the final band cannot be reached from ``soc0``."""
    b = veh.battery
    if soc_points < 3:
        raise ValueError("soc_points must be >= 3")
    t0 = time.perf_counter()
    x0, x1 = b.soc_min, b.soc_max
    dx = (x1 - x0) / (soc_points - 1)
    n = table.n_steps
    fuel = np.ascontiguousarray(table.fuel)
    p_el = np.ascontiguousarray(table.p_el)
    bat = (np.ascontiguousarray(b.soc, float), np.ascontiguousarray(b.ocv, float),
           np.ascontiguousarray(b.r_discharge, float), np.ascontiguousarray(b.r_charge, float),
           float(b.voltage_min), float(b.voltage_max), float(b.coulombic_efficiency), table.dt / b.capacity)
    lo, hi, j_lo, j_hi = (np.empty(n + 1) for _ in range(4))
    f_lo, f_hi = max(soc0 - final_tol, x0), min(soc0 + final_tol, x1)
    _boundary(fuel, p_el, x0, x1, f_lo, f_hi, *bat, lo, hi, j_lo, j_hi)
    J = np.empty((n + 1, soc_points))
    _backward(fuel, p_el, x0, dx, soc_points, *bat, lo, hi, j_lo, j_hi, J)
    soc = np.full(n + 1, np.nan)
    ctrl = np.full(n, -1, np.int64)
    done = _forward(soc0, fuel, p_el, x0, dx, soc_points, *bat, lo, hi, j_lo, j_hi, J, soc, ctrl)
    elapsed = time.perf_counter() - t0
    if done < n:
        raise ValueError(f"no admissible control reaches the final SOC band from step {done} "
                         f"(SOC {soc[done]:.4f}); widen the band or refine the grid")
    rows = np.arange(n)
    fuel_kg = float(np.sum(fuel[rows, ctrl]))
    litres = fuel_kg / veh.engine.fuel_density * 1000.0
    return DPResult(
        cycle=cycle_name, fuel_kg=fuel_kg, fuel_l_per_100km=litres / max(table.distance_m / 1e5, 1e-12),
        distance_m=table.distance_m, soc=soc, control=ctrl, gear=table.gear_of(ctrl), ev=table.is_ev(ctrl),
        t_m=table.t_m[rows, ctrl], t_e=table.t_e[rows, ctrl], w_e=table.w_e[rows, ctrl],
        w_in=table.w_in[rows, ctrl], v=table.v, fuel_step=fuel[rows, ctrl], dt=table.dt, soc_points=soc_points, n_gears=table.n_gears,
        n_splits=table.n_splits, final_band=(f_lo, f_hi), time_s=elapsed, capped_steps=table.capped_steps)


def optimise(cycle, vehicle=None, soc0: float = 0.6, soc_points: int = 301, n_splits: int = 41,
             final_tol: float = 5e-4) -> DPResult:
    """Load the cycle and vehicle (names or objects), build the control table and solve.
    ``time_s`` of the result is the DP's own time (boundary lines, backward and forward pass)."""
    from hevval.models.params import default_vehicle_dir, load_vehicle
    from hevval.sim.cycles import Cycle, load_cycle

    cyc = cycle if isinstance(cycle, Cycle) else load_cycle(cycle)
    veh = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle or default_vehicle_dir())
    table = control_table(cyc, veh, n_splits=n_splits)
    return solve(table, veh, soc0=soc0, soc_points=soc_points, final_tol=final_tol, cycle_name=cyc.name)
