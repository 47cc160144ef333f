"""Driveline and vehicle body: wheel torque (23), tractive force (24), road
load (25), longitudinal dynamics (26), rotating-mass factor (27).

Units: speed V [m/s], torque [N m], force [N], mass [kg].  The mechanical
brake torque ``brake_torque`` is a magnitude at the wheels that opposes motion.
"""

from __future__ import annotations

import numpy as np

from hevval.models.params import AmtParams, BodyParams, EngineParams, MotorParams

def wheel_torque(output_torque, p: BodyParams) -> np.ndarray:
    """Torque at the wheels from the gearbox output torque through the final drive, eq. (23)."""
    to = np.asarray(output_torque, dtype=float)
    i0, eta = p.final_drive_ratio, p.final_drive_efficiency
    return np.where(to >= 0, i0 * eta * to, i0 * to / eta)


def tractive_force(output_torque, p: BodyParams) -> np.ndarray:
    """Force at the tyre contact, F_t = T_w / r, eq. (24)."""
    return wheel_torque(output_torque, p) / p.wheel_radius


def road_load(speed, p: BodyParams) -> np.ndarray:
    """Coast-down road load F = A + B V + C V^2 [N], eq. (25), for V > 0; zero at standstill."""
    v = np.asarray(speed, dtype=float)
    return np.where(v > 0, p.road_load_a + p.road_load_b * v + p.road_load_c * v * v, 0.0)


def rotating_mass_factor(body: BodyParams, gear=None, amt: AmtParams | None = None,
                         engine: EngineParams | None = None, motor: MotorParams | None = None,
                         clutch_locked: bool = True):
    """delta = 1 + [J_w + (J_in + J_m + J_e) (i_g i_0)^2] / (m r^2), eq. (27).

    With ``gear=None`` only the parts downstream of the gearbox output count
    (the wheels): that is the right factor when the vehicle is driven by a
    *measured* output-shaft torque, which already contains the inertial torque
    of everything upstream.  With a gear (and the amt, engine, motor params)
    the input-shaft, motor and (if the clutch is locked) engine inertias are
    reflected through the engaged gear; neutral reflects nothing.
    """
    m_r2 = body.mass * body.wheel_radius ** 2
    base = 1.0 + body.wheel_inertia / m_r2
    if gear is None:
        return base
    from hevval.models.amt import ratio

    j_up = amt.input_inertia + motor.inertia + (engine.inertia if clutch_locked else 0.0)
    i_total = ratio(gear, amt) * body.final_drive_ratio
    return base + j_up * i_total ** 2 / m_r2


def acceleration(output_torque, brake_torque, speed, delta, p: BodyParams, grade=0.0) -> np.ndarray:
    """dV/dt [m/s^2] from delta m dV/dt = F_t - T_b/r - F_road - m g sin(theta), eq. (26)."""
    from hevval.models.params import G

    f = (tractive_force(output_torque, p) - np.abs(brake_torque) / p.wheel_radius
         - road_load(speed, p) - p.mass * G * np.sin(grade))
    return f / (delta * p.mass)


def speed_from_output_torque(t, output_torque, brake_torque, v0: float, p: BodyParams,
                             delta: float | np.ndarray | None = None) -> np.ndarray:
    """Integrate eq. (26) from ``v0`` [m/s] with measured output torque and brake torque.

    Heun's method on the sample grid ``t`` [s] with inputs held linear between
    samples.  Brakes and road load can stop the vehicle but never reverse it:
    V is kept at or above zero.  ``delta`` defaults to the downstream-only
    rotating-mass factor (see :func:`rotating_mass_factor`).
    """
    t = np.asarray(t, dtype=float)
    to = np.asarray(output_torque, dtype=float)
    tb = np.asarray(brake_torque, dtype=float)
    d = np.broadcast_to(rotating_mass_factor(p) if delta is None else delta, t.shape)
    v = np.empty_like(t)
    v[0] = max(v0, 0.0)
    # Precompute the speed-independent part of the force; the loop only adds road load.
    f_drive = tractive_force(to, p) - np.abs(tb) / p.wheel_radius
    inv_m = 1.0 / (d * p.mass)
    a, b, c = p.road_load_a, p.road_load_b, p.road_load_c
    for k in range(t.size - 1):
        h = t[k + 1] - t[k]
        vk = v[k]
        rl = a + b * vk + c * vk * vk if vk > 0 else 0.0
        k1 = (f_drive[k] - rl) * inv_m[k]
        vp = max(vk + h * k1, 0.0)
        rl2 = a + b * vp + c * vp * vp if vp > 0 else 0.0
        k2 = (f_drive[k + 1] - rl2) * inv_m[k + 1]
        v[k + 1] = max(vk + 0.5 * h * (k1 + k2), 0.0)
    return v
