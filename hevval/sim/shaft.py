r"""Compliant driveline with backlash: one torsional spring-damper with a dead zone between the
final drive and the vehicle ([driveline] model = "compliant"; issue 12, item 7).

The rigid model (:mod:`hevval.sim.driveline`) ties the input shaft to the vehicle, w_in = i_g i_0 V / r.
A real driveline has a driveshaft, axle shafts and tyres that twist, and clearances (gear teeth,
splines, joints) that open when the torque reverses.  Here they are lumped into ONE element
placed at the wheel side of the final drive (all angles, stiffness, damping and backlash are
wheel-side quantities: a spring k_o at the gearbox output is k_o i_0^2 here, a backlash there
beta_o / i_0)::

    engine J_e -clutch- [input shaft J_in + motor J_m] -gearbox i_g,eta_g- final drive i_0,eta_0 -[ k, c | gap 2 beta ]- vehicle M
    '------ upstream body (speed w_in; J_e only when the clutch is locked) ------'   angle w_in/(i_g i_0)     angle V/r

States (besides w_in, w_e, V): the twist theta = phi_fd - phi_v [rad] between the final-drive output
(phi_fd' = w_in / G, G = i_g i_0) and the vehicle's rolling angle (phi_v' = V / r), positive when
the driveline drives.  Shaft torque at the wheel [N m], + driving::

    T_s = k dz(theta) + c d/dt dz(theta),   dz(theta) = sign(theta) max(|theta| - beta, 0)

(no torque inside the gap of total width 2 beta, k (theta -/+ beta) outside; the damper acts only
in contact).  Two bodies with the gear engaged, eqs. (16), (23), (26), (27) with the shaft between:

    J_up dw_in/dt = T_src - T_gi,        T_gi = T_s / (G E)   (E = eta_g eta_0 for T_s > 0, 1/(eta_g eta_0) dragged)
    M dV/dt       = T_s / r - F_b - F_road(V)                 (M = m + J_w / r^2)

T_src, J_up as in the rigid model (engine + motor, locked; clutch + motor, slipping or open).
Reflected to the wheel side the upstream body is J_1 = J_up G^2 E, the vehicle J_2 = M r^2, and the
first torsional mode (in contact) has sqrt(k / J_eq), J_eq = J_1 J_2 / (J_1 + J_2).

Numerics.  With the clutch open in a high gear J_1 is tiny (0.25 kg m^2 x (0.73 x 4.18)^2 = 2.3 kg m^2):
the mode is far above the 50 Hz Nyquist rate of dt = 10 ms and explicit Euler diverges.  The step is
implicit: the trapezoidal rule on the speeds and the twist (Delta theta = dt (u_mid - w_mid)) with
the spring torque as the DISCRETE GRADIENT of its potential V(theta) = k dz(theta)^2 / 2 and the
damper on the increment of the dead zone's output, both held over the step::

    T_s = (V(theta_1) - V(theta_0)) / (theta_1 - theta_0) + c (dz(theta_1) - dz(theta_0)) / dt

In one contact piece this is exactly the trapezoidal rule, k (dz_0 + dz_1)/2 + c Delta theta/dt; across the
gap it is the same formula, so the contact state is NOT frozen: the step that reaches or leaves
contact gets the torque of the part of the step in contact.  Eliminating the speeds leaves one
scalar equation Delta theta + a T_s(Delta theta) = dt R_0 (a = dt^2 / (2 J_eq)), strictly increasing, so one
root; on each of the three pieces (below, inside, above the gap) it is linear or quadratic and is
solved in closed form.  The efficiency direction is picked like the rigid solve's (driving first,
then dragged: T_s a(E(T_s)) is monotone, so one is consistent).

Why this and not backward Euler: (i) energy is exact: T_s Delta theta = Delta V + c Delta dz Delta theta / dt
identically, so the spring's potential change and the damper's loss (booked from the spring's own
angles, ``e_shaft_pe`` and ``e_shaft_damp``) close the energy balance to rounding, with no numerical
dissipation to book; (ii) the discrete energy never grows, whatever the step, the gap or the stiffness:
unconditionally stable also across the backlash; (iii) a resolved mode keeps its amplitude and damping
(backward Euler would add a numerical damping ratio of about omega dt / 2, 0.08 at 2.6 Hz, as much as
the physical one).

Where the contact's damping time is NOT resolved (c dt / J_eq > 1: clutch open from 2nd gear up,
clutch locked in 5th/6th: the overdamped fast pole c / J_1 reaches 3000 1/s) the trapezoidal rule
would let that pole alternate from step to step ((1 - h)/(1 + h) -> -1): a clunk into the contact
bounces the input shaft back, the HCU sees a spurious speed step (on CTCBC this moved the fuel by
1.4 %).  There the twist advances with the END-of-step relative speed instead
(Delta theta = dt rel_1, weight ``tw`` = 1 instead of 1/2; same closed-form solve, forces unchanged):
L-stable for the damper-dominated pole, no bounce beyond the physical one.  Its energy error, the
bodies' work on the shaft beyond the spring's and damper's own, T_s (dt rel_mid - Delta theta), is
booked from its closed form as ``e_shaft_num`` (positive: it dissipates; 0.3 kJ on CTCBC; zero to
rounding on the trapezoidal steps), so the balance still closes to rounding.

Neutral (and speed testing): the gearbox output side has no inertia of its own (output shaft and
driveshaft are neglected), so the vehicle alone carries the shaft's far end: the spring relaxes at
once to the edge of the gap (theta -= dz(theta)), its potential energy booked as damper loss (the AMT
disengages under |T_gi| < T_dis only, so this is at most a few J), and the vehicle coasts as in the
rigid model.  At engagement there is no synchroniser snap: the massless output takes the input
shaft's speed and the remaining speed difference (inside the synchronisation window) is the shaft's
initial relative speed.  A locked clutch's lock impact is with the upstream body only (the spring
transmits no impulse), and the lock/unlock decision uses the upstream body with the shaft's gearbox
torque as its load (:func:`hevval.sim.clutch.state_step`).

Stop: the vehicle never rolls back (as in the rigid model).  If the free step would end below V = 0,
the step is solved again with the vehicle held (V_1 = 0; the brake or standstill gives exactly the
force that holds it, booked as brake work over the distance of that step).

Units SI; wheel-side angles [rad], k [N m/rad], c [N m s/rad], beta [rad].
"""

from __future__ import annotations

import math

from hevval.sim import driveline
from hevval.sim._jit import component, kernel
from hevval.sim._records import VehicleState, params
from hevval.sim.layout import S_E_SHAFT_DAMP, S_E_SHAFT_NUM, S_E_SHAFT_PE


@kernel
def dead_zone(th, beta):
    """dz(theta) [rad]: the twist beyond the gap, 0 inside it."""
    if th > beta:
        return th - beta
    if th < -beta:
        return th + beta
    return 0.0


@kernel
def spring_torque(th0, th1, dz0, dz1, k):
    """The discrete gradient (V(theta_1) - V(theta_0)) / (theta_1 - theta_0) of V = k dz^2 / 2 [N m]
    (k dz(theta) when theta_1 = theta_0); in one contact piece k (dz_0 + dz_1) / 2."""
    if (dz0 > 0.0 and dz1 > 0.0) or (dz0 < 0.0 and dz1 < 0.0):
        return 0.5 * k * (dz0 + dz1)
    if dz0 == 0.0 and dz1 == 0.0:
        return 0.0
    return 0.5 * k * (dz1 * dz1 - dz0 * dz0) / (th1 - th0)


@kernel
def shaft_torque(th0, th1, k, c, beta, dt):
    """Shaft torque at the wheel [N m] held over a step from twist ``th0`` to ``th1`` [rad]."""
    dz0 = dead_zone(th0, beta)
    dz1 = dead_zone(th1, beta)
    return spring_torque(th0, th1, dz0, dz1, k) + c * (dz1 - dz0) / dt


@kernel
def _residual(y, th0, b, a, k, c, beta, dt):
    return (y - th0) + a * shaft_torque(th0, y, k, c, beta, dt) - b


@kernel
def twist_increment(th0, b, a, k, c, beta, dt):
    """The root d of d + a T_s(th0, th0 + d) = b (b = dt R_0 [rad], a = dt^2 / (2 J_eq) [rad/(N m)]),
    in closed form on the piece (below, inside, above the gap) where it lies."""
    if _residual(beta, th0, b, a, k, c, beta, dt) < 0.0:
        s, lo, hi = 1.0, beta, math.inf
    elif _residual(-beta, th0, b, a, k, c, beta, dt) > 0.0:
        s, lo, hi = -1.0, -math.inf, -beta
    else:
        s, lo, hi = 0.0, -beta, beta
    dz0 = dead_zone(th0, beta)
    ac = a * c / dt
    if s != 0.0:
        if s * th0 >= beta:  # already in this contact piece: the trapezoidal rule, linear
            return (b - a * k * dz0) / (1.0 + 0.5 * a * k + ac)
        e = th0 - s * beta
        qa = 1.0 + 0.5 * a * k + ac
        qb = a * k * e + ac * (e - dz0) - b
        qc = 0.5 * a * k * e * e - 0.5 * a * k * dz0 * dz0
    else:
        if abs(th0) <= beta:  # free flight inside the gap
            return min(max(th0 + b, lo), hi) - th0
        qa = 1.0
        qb = -ac * dz0 - b
        qc = -0.5 * a * k * dz0 * dz0
    # d (qa d + qb) + qc = 0 on this piece (the multiplied form of the residual): one root lies in it
    sq = math.sqrt(max(qb * qb - 4.0 * qa * qc, 0.0))
    q = -0.5 * (qb + sq) if qb >= 0.0 else -0.5 * (qb - sq)
    y1 = min(max(th0 + q / qa, lo), hi)
    y2 = min(max(th0 + (qc / q if q != 0.0 else q / qa), lo), hi)
    if abs(_residual(y1, th0, b, a, k, c, beta, dt)) <= abs(_residual(y2, th0, b, a, k, c, beta, dt)):
        return y1 - th0
    return y2 - th0


@kernel
def solve_twist(th0, r0, inv_j1, inv_j2, e_drv, k, c, beta, dt, tw):
    """Twist increment [rad], shaft torque [N m] and efficiency factor E of the step:
    ``r0`` [rad/s] is the relative speed the twist advances with (weight ``tw`` on the step's end)
    without the shaft torque, ``inv_j1`` the reciprocal upstream inertia at the wheel for E = 1,
    ``inv_j2`` the vehicle's [1/(kg m^2)]."""
    b = dt * r0
    h = tw * dt * dt
    d = twist_increment(th0, b, h * (inv_j1 / e_drv + inv_j2), k, c, beta, dt)
    ts = shaft_torque(th0, th0 + d, k, c, beta, dt)
    if ts >= 0.0:
        return d, ts, e_drv
    d = twist_increment(th0, b, h * (inv_j1 * e_drv + inv_j2), k, c, beta, dt)
    ts = shaft_torque(th0, th0 + d, k, c, beta, dt)
    return d, ts, 1.0 / e_drv


@kernel
def step(engaged, locked, t_e, t_m, t_c, v, w_in, w_e, th, kk, i_g, eta_g, f_b, f_rl, m_eff, S, P):
    """One step of the compliant driveline; arguments and the first nine returns as
    :func:`hevval.sim.driveline.step` (the wheel torque is the shaft torque), then the twist [rad]
    and the shaft's relative speed at mid-step [rad/s] (final-drive output minus V / r).  Books the
    spring's potential-energy change and the damper's loss into ``S``."""
    p = params(P)  # a call, not inlined: the record is opened here (only the fields read are loaded)
    dt = p.run.dt
    k, c, beta = p.driveline.shaft_k, p.driveline.shaft_c, p.driveline.shaft_beta
    if not engaged:
        dz0 = dead_zone(th, beta)
        if dz0 != 0.0:  # the shaft relaxes into the gap: its energy goes into the damper
            pe = 0.5 * k * dz0 * dz0
            S[S_E_SHAFT_PE] -= pe
            S[S_E_SHAFT_DAMP] += pe
            th -= dz0
        v, w_in, w_e, a_v, t_c, t_gi, t_go, t_w, f_b_app = driveline.step(
            False, locked, t_e, t_m, t_c, v, w_in, w_e, kk, i_g, eta_g, f_b, f_rl, m_eff, p)
        return v, w_in, w_e, a_v, t_c, t_gi, t_go, t_w, f_b_app, th, 0.0
    j_e, j_in, j_m = p.engine.j_e, p.driveline.j_in, p.motor.j_m
    i0, eta0, r = p.driveline.i0, p.driveline.eta0, p.body.wheel_radius
    g = i_g * i0
    if locked:
        t_src, j_up = t_e + t_m, j_e + j_in + j_m
    else:
        t_src, j_up = t_c + t_m, j_in + j_m
    e_drv = eta_g * eta0
    inv_j1 = 1.0 / (j_up * g * g)  # E = 1
    inv_j2 = 1.0 / (m_eff * r * r)
    # trapezoidal where the contact's damping time J_eq / c is resolved, else the twist advances
    # with the end-of-step relative speed (L-stable: an unresolved overdamped contact does not
    # bounce); the second's energy error is booked as the shaft's numerical loss
    tw = 0.5 if c * dt * (inv_j1 / e_drv + inv_j2) <= 1.0 else 1.0
    u0 = w_in / g
    w0 = v / r
    acc_up = t_src / (j_up * g)  # upstream's acceleration at the wheel side without the shaft [rad/s^2]
    acc_v = -(f_b + f_rl) / (m_eff * r)
    d, ts, e = solve_twist(th, u0 - w0 + tw * dt * (acc_up - acc_v), inv_j1, inv_j2, e_drv, k, c, beta, dt, tw)
    v_new = v + dt * (ts / r - f_b - f_rl) / m_eff
    held = v_new < 0.0
    if held:  # the vehicle would roll back: held at V = 0 for this step
        d, ts, e = solve_twist(th, u0 - (1.0 - tw) * w0 + tw * dt * acc_up, inv_j1, 0.0, e_drv, k, c, beta, dt, tw)
        v_new = 0.0
    t_gi = ts / (g * e)
    w_in_new = w_in + dt * (t_src - t_gi) / j_up
    th_new = th + d
    dz0 = dead_zone(th, beta)
    dz1 = dead_zone(th_new, beta)
    S[S_E_SHAFT_PE] += 0.5 * k * (dz1 * dz1 - dz0 * dz0)
    S[S_E_SHAFT_DAMP] += c * (dz1 - dz0) * d / dt
    t_go = ts / (i0 * eta0) if ts >= 0.0 else ts * eta0 / i0
    a_v = (v_new - v) / dt
    f_b_app = f_b
    if held:  # exactly what holds the vehicle (0 at rest: no motion, no work)
        f_b_app = ts / r - f_rl - m_eff * a_v if v > 0.0 else 0.0
    rel = 0.5 * (u0 + w_in_new / g) - 0.5 * (w0 + v_new / r)
    S[S_E_SHAFT_NUM] += ts * (dt * rel - d)  # the bodies' work on the shaft beyond its own: 0 when trapezoidal
    if locked:
        t_c = t_e - j_e * (w_in_new - w_in) / dt
        w_e = w_in_new
    else:
        w_e = max(w_e + dt * (t_e - t_c) / j_e, 0.0)
    return v_new, w_in_new, w_e, a_v, t_c, t_gi, t_go, ts, f_b_app, th_new, rel


@component
def advance(veh, compliant, engaged, locked, t_e, t_m, t_c, kk, i_g, eta_g, f_b, f_rl, m_eff, S, P):
    """One step of the driveline and vehicle dynamics (14)-(27) from the vehicle state ``veh``
    (:class:`~hevval.sim._records.VehicleState`): :func:`step` with the compliant shaft, else the
    rigid :func:`hevval.sim.driveline.step` (twist kept, relative speed 0).  Returns (the state
    after, its distance advanced by the step's mean speed, then the returns of
    :func:`hevval.sim.driveline.step` from the acceleration on: a_v, t_c, t_gi, t_go, t_w, f_b)."""
    p = params(P)
    if compliant:
        v, w_in, w_e, a_v, t_c, t_gi, t_go, t_w, f_b_app, th, rel = step(
            engaged, locked, t_e, t_m, t_c, veh.v, veh.w_in, veh.w_e, veh.twist, kk, i_g, eta_g, f_b, f_rl, m_eff, S, P)
    else:
        v, w_in, w_e, a_v, t_c, t_gi, t_go, t_w, f_b_app = driveline.step(
            engaged, locked, t_e, t_m, t_c, veh.v, veh.w_in, veh.w_e, kk, i_g, eta_g, f_b, f_rl, m_eff, p)
        th, rel = veh.twist, 0.0
    x = veh.x + 0.5 * (veh.v + v) * p.run.dt
    return VehicleState(v, x, w_in, w_e, th, rel), a_v, t_c, t_gi, t_go, t_w, f_b_app
