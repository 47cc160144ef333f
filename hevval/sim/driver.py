"""Driver model: PI speed tracking with feed-forward from the cycle.

The driver asks for a tractive force

    F = m_eff (a_ff + kp e + ki int e) + F_road(V_ref),     e = V_ref - V      [N]

(a_ff: the cycle's acceleration a little ahead, ``preview``), and turns it into
pedals: a positive force into the accelerator (the fraction of the
powertrain's maximum input torque that gives F through the engaged gear), a
negative one into the brake pedal (the fraction of the maximum wheel brake
torque).  The accelerator released while moving is the request for
regenerative braking (paper 3.1.2); what the brake pedal asks beyond the
motor's regeneration goes to the mechanical brake (:mod:`hevval.sim.hcu`).
The speed the driver aims at comes from :func:`hevval.sim.reference.reference`.
"""

from __future__ import annotations

from hevval.sim._jit import component, kernel
from hevval.sim._records import DriverState
from hevval.sim.plant import road_load


@kernel
def driver_force(err, integ, a_ff, f_road_ref, m_eff, kp, ki):
    """Requested tractive force [N] (positive forward)."""
    return m_eff * (a_ff + kp * err + ki * integ) + f_road_ref


@kernel
def soft_stop_brake(v, m_eff, f_road, v_soft, a_soft):
    """Largest brake force [N] a driver uses just before standstill.

    A bus driver eases off the brake as the bus comes to rest, so that it
    does not lurch when the wheels stop: the deceleration allowed falls
    linearly from ``a_soft`` [m/s^2] at ``v_soft`` [m/s] to zero at rest (the
    road load alone then stops it).  Returns the brake force on top of the
    road load, >= 0.
    """
    return max(m_eff * a_soft * v / v_soft - f_road, 0.0)


@kernel
def pedals(force, wheel_radius, i_total, eta_total, t_max_input, brake_max):
    """(accelerator 0..1, brake 0..1, saturated) for a requested force [N].

    ``i_total`` = i_g i_0 of the gear the force goes through, ``t_max_input``
    the maximum input-shaft torque [N m] (engine full load + motor maximum),
    ``brake_max`` the maximum wheel brake torque [N m].
    """
    if force >= 0.0:
        t_in = force * wheel_radius / (i_total * eta_total)
        acc = t_in / max(t_max_input, 1.0)
        if acc > 1.0:
            return 1.0, 0.0, True
        return acc, 0.0, False
    brk = -force * wheel_radius / brake_max
    if brk > 1.0:
        return 0.0, 1.0, True
    return 0.0, brk, False


@component
def step(ds, v_ref, a_ff, v, m_eff, i_tot, eta_tot, t_max_in, p):
    """One driver step from its state ``ds`` (:class:`~hevval.sim._records.DriverState`):
    (accelerator 0..1, brake pedal 0..1, the state after) from the reference
    ``v_ref`` [m/s] and feed-forward ``a_ff`` [m/s^2], the vehicle speed ``v`` and the drive
    path the driver feels (total ratio ``i_tot``, efficiency ``eta_tot``, the powertrain's
    largest input torque ``t_max_in`` [N m]).  Near standstill the brake eases off to the soft
    stop; stopped on a stop of the cycle the bus is held on the brake; the integrator is held
    while a pedal saturates (anti-windup)."""
    err = v_ref - v
    i_drv = ds.i_drv
    f_req = driver_force(err, i_drv, a_ff, road_load(v_ref, p.body.rl_a, p.body.rl_b, p.body.rl_c),
                         m_eff * 1.05, p.driver.drv_kp, p.driver.drv_ki)
    if f_req < 0.0 and v < p.driver.soft_stop_v:
        f_req = max(f_req, -soft_stop_brake(v, m_eff, road_load(v, p.body.rl_a, p.body.rl_b, p.body.rl_c),
                                            p.driver.soft_stop_v, p.driver.soft_stop_a))
    accel, brake, sat = pedals(f_req, p.body.wheel_radius, i_tot, eta_tot, t_max_in, p.body.brake_max)
    if v_ref <= 0.0 and v < 1e-3:  # stopped: hold the bus on the brake
        accel, brake, sat = 0.0, max(brake, 0.3), False
        i_drv = 0.0
    elif not sat:
        i_drv += err * p.run.dt
    return accel, brake, DriverState(i_drv)
