"""Compiled twins of the subsystem models (:mod:`hevval.models`) for the step loop.

Each function is the scalar version of the array function named in its
docstring, with the same equation, units and sign conventions;
``tests/test_sim_twins.py`` compares every twin with its model function on
random inputs.  The state machines and the rigid-shaft integrator that use
them are in :mod:`hevval.sim.loop`.
"""

from __future__ import annotations

import math

from hevval.models.maps import interp1_scalar
from hevval.sim._jit import kernel

interp1 = kernel(interp1_scalar)


@kernel
def _cell(xs, x):
    """Index i of the grid cell [xs[i], xs[i+1]] holding ``x`` (already clamped), by bisection."""
    lo, hi = 0, xs.shape[0] - 1
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if xs[mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo


@kernel
def _bilinear(z, i, j, fx, fy):
    """The bilinear blend of the map ``z`` in cell (i, j) at fractions (fx, fy) of it."""
    return ((1 - fx) * (1 - fy) * z[i, j] + fx * (1 - fy) * z[i + 1, j]
            + (1 - fx) * fy * z[i, j + 1] + fx * fy * z[i + 1, j + 1])


@kernel
def interp2(xs, ys, z, x, y):
    """Twin of :func:`hevval.models.maps.interp2` (clamped bilinear); the same arithmetic as
    :func:`hevval.models.maps.interp2_scalar` with a bisection instead of a linear cell search."""
    nx, ny = xs.shape[0], ys.shape[0]
    x = min(max(x, xs[0]), xs[nx - 1])
    y = min(max(y, ys[0]), ys[ny - 1])
    i = _cell(xs, x)
    j = _cell(ys, y)
    fx = (x - xs[i]) / (xs[i + 1] - xs[i])
    fy = (y - ys[j]) / (ys[j + 1] - ys[j])
    return _bilinear(z, i, j, fx, fy)


@kernel
def interp2_pair(xs, ys, z1, z2, x, y):
    """:func:`interp2` of two maps on the same grid at the same point (one cell search)."""
    nx, ny = xs.shape[0], ys.shape[0]
    x = min(max(x, xs[0]), xs[nx - 1])
    y = min(max(y, ys[0]), ys[ny - 1])
    i = _cell(xs, x)
    j = _cell(ys, y)
    fx = (x - xs[i]) / (xs[i + 1] - xs[i])
    fy = (y - ys[j]) / (ys[j + 1] - ys[j])
    return _bilinear(z1, i, j, fx, fy), _bilinear(z2, i, j, fx, fy)


# -- engine (2)-(3) ---------------------------------------------------------------------
@kernel
def engine_torque(throttle, w, fl_x, fl_max, fl_mot):
    """Twin of :func:`hevval.models.engine.torque`, eq. (2): T_mot + a (T_max - T_mot) [N m]."""
    a = min(max(throttle, 0.0), 1.0)
    t_max = interp1(fl_x, fl_max, w)
    t_mot = interp1(fl_x, fl_mot, w)
    return t_mot + a * (t_max - t_mot)


@kernel
def throttle_for_torque(t_dem, w, fl_x, fl_max, fl_mot):
    """Twin of :func:`hevval.models.engine.throttle_for_torque`: throttle 0..1 giving ``t_dem`` [N m]."""
    t_max = interp1(fl_x, fl_max, w)
    t_mot = interp1(fl_x, fl_mot, w)
    span = max(t_max - t_mot, 1e-9)
    return min(max((t_dem - t_mot) / span, 0.0), 1.0)


@kernel
def fuel_rate(t_e, w, fm_x, fm_y, fm_z):
    """Twin of :func:`hevval.models.engine.fuel_rate`, eq. (3): fuel mass flow [kg/s], >= 0."""
    return max(interp2(fm_x, fm_y, fm_z, w, t_e), 0.0)


# -- motor (4)-(7) ----------------------------------------------------------------------
@kernel
def motor_limits(w, ml_x, ml_max, ml_min):
    """Twin of :func:`hevval.models.motor.torque_limits`, eq. (4): (min <= 0, max >= 0) [N m]."""
    aw = abs(w)
    return interp1(ml_x, ml_min, aw), interp1(ml_x, ml_max, aw)


@kernel
def motor_power(t_m, w, mp_x, mp_y, mp_z):
    """Twin of :func:`hevval.models.motor.electric_power`, eqs. (6)-(7): P_el [W], + drawn from the bus."""
    return interp2(mp_x, mp_y, mp_z, abs(w), t_m)


# -- battery (8)-(11) -------------------------------------------------------------------
@kernel
def battery_ocv(soc, b_soc, b_ocv):
    """Twin of :func:`hevval.models.battery.open_circuit_voltage` [V]."""
    return interp1(b_soc, b_ocv, soc)


@kernel
def battery_resistance(soc, current, b_soc, b_rd, b_rc):
    """Twin of :func:`hevval.models.battery.internal_resistance`, eq. (9) [ohm]; charge R for I > 0."""
    if current > 0:
        return interp1(b_soc, b_rc, soc)
    return interp1(b_soc, b_rd, soc)


@kernel
def battery_current(power, soc, b_soc, b_ocv, b_rd, b_rc):
    """Twin of :func:`hevval.models.battery.current_from_power`, eq. (10): I [A, + charging]
    from terminal power [W, + charging]; a discharge beyond V_oc^2/(4R) is clipped."""
    voc = battery_ocv(soc, b_soc, b_ocv)
    r = battery_resistance(soc, power, b_soc, b_rd, b_rc)
    disc = max(voc * voc + 4.0 * r * power, 0.0)
    return (-voc + math.sqrt(disc)) / (2.0 * r)


# -- clutch (12)-(13) -------------------------------------------------------------------
@kernel
def clutch_capacity(x, c_x, c_t):
    """Twin of :func:`hevval.models.clutch.torque_capacity`, eq. (13): kinetic capacity [N m]."""
    return interp1(c_x, c_t, x)


@kernel
def clutch_position_for_torque(t_c, c_x, c_t):
    """Inverse of eq. (13): the smallest actuator position [rad] whose capacity reaches ``t_c`` [N m]."""
    n = c_x.shape[0]
    if t_c <= 0.0:
        return 0.0
    if t_c >= c_t[n - 1]:
        return c_x[n - 1]
    for k in range(1, n):
        if c_t[k] >= t_c:
            lo, hi = c_t[k - 1], c_t[k]
            f = (t_c - lo) / (hi - lo) if hi > lo else 1.0
            return c_x[k - 1] + f * (c_x[k] - c_x[k - 1])
    return c_x[n - 1]


@kernel
def lag(y, u, a):
    """One exact (zero-order-hold) step of tau dy/dt + y = u with a = exp(-dt/tau): eqs. (5), (12),
    the same discretisation as :func:`hevval.models.dynamics.first_order_lag`."""
    return a * y + (1.0 - a) * u


# -- AMT (16) and driveline (23)-(25) ---------------------------------------------------
@kernel
def through_efficiency(t_in, ratio, eta):
    """Twin of eq. (16)/(23) (:func:`hevval.models.amt.output_torque`, :func:`hevval.models.vehicle.wheel_torque`):
    T_out = i eta T_in when driving, i T_in / eta when dragged (T_in < 0)."""
    if t_in >= 0.0:
        return ratio * eta * t_in
    return ratio * t_in / eta


@kernel
def road_load(v, a, b, c):
    """Twin of :func:`hevval.models.vehicle.road_load`, eq. (25): A + B V + C V^2 [N] for V > 0, else 0."""
    if v > 0.0:
        return a + b * v + c * v * v
    return 0.0
