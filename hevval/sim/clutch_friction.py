"""Dry-clutch friction varying with slip speed and facing temperature (true-plant variant,
issue 12 item 7).

The nominal plant's kinetic capacity T_c,max(x) (13) assumes a constant friction
coefficient mu_0.  A real organic facing's kinetic mu changes with the sliding speed and
falls ("fades") when the facings get hot.  The variant multiplies the capacity by

    f(s, T) = [1 + k_s min(|s|, s_sat) / s_sat] * max(1 - k_f max(T - T_fade, 0), F_MIN)

s = w_e - w_in the slip [rad/s], T the facings' temperature [degC]; k_s the relative change
of mu from zero slip to the saturation slip s_sat (``friction_slip_gain``; > 0, mu rising
with slip: the positive slope d mu / d s that keeps organic facings free of judder,
Centea, Rahnejat & Menday, Proc. IMechE D 213 (1999) on judder propensity against the
mu(slip) slope, a linear mu(slip) being the form they and most driveline judder models
use); k_f the relative loss of mu per kelvin above the onset T_fade (``friction_fade_per_K``;
linear fade, a first-order fit of the sharp mu decline of phenolic-resin facings above
250-300 degC, Pisaturo & Senatore, Appl. Therm. Eng. (2016)); F_MIN = 0.1 a floor (a
facing faded that far is burnt; the model is not meant to go there).  Heavy-duty truck
measurements found almost no slip-speed dependence of the transmitted torque
(Myklebust & Eriksson, IEEE/ASME Trans. Mechatronics (2015)), so k_s is small.

The factor multiplies the capacity wherever the plant uses it: the slipping torque
sign(s) f T_c,max (12) and the static capacity gamma f(0, T) T_c,max that decides locking
and breaking away (13) -- the static friction follows the kinetic one at zero slip.  The
HCU's inverse ``clutch_position_for_torque`` keeps the NOMINAL curve: the controller does
not know the real friction.  Slip and temperature are those at the step's start.

Facing temperature: one thermal node (pressure plate, flywheel face and facings),

    C_th dT/dt = P_slip - (T - T_amb) / R_th,     T(0) = T_amb,

P_slip the clutch loss the energy book-keeping books in this step (slip power t_c s at
mid-step speeds plus the kinetic energy a lock dissipates), constant over the step.  Exact
(zero-order-hold) discretisation, written so that it stays exact as R_th grows:

    T_k+1 = T_k + (T_amb - T_k) b + (g / dt) E_k,   b = 1 - exp(-dt / (R_th C_th)),  g = R_th b,

E_k [J] the step's booked clutch loss (g / dt -> 1 / C_th adiabatically).  The heat stored
in the node is a part of that loss, so nothing new is booked in the energy balance.  With
k_s = k_f = 0 (the reference bus) f = 1 exactly and the capacity is the nominal one bit for
bit; the temperature is still computed (STATS ``clutch_temp_max``, ``clutch_temp_final``).
"""

from __future__ import annotations

import math

from hevval.sim._jit import component
from hevval.sim._records import ClutchState
from hevval.sim.layout import S_CLUTCH_TEMP_FINAL, S_CLUTCH_TEMP_MAX, S_E_CLUTCH_LOSS
from hevval.sim.plant import clutch_capacity

F_MIN = 0.1  #: the factor's floor [-]


@component
def factor(slip, temp, p):
    """f(s, T) [-] of the capacity at slip ``slip`` [rad/s] and facing temperature ``temp`` [degC]."""
    f = 1.0
    k_s = p.clutch.cl_slip_gain
    if k_s != 0.0:
        s_sat = p.clutch.cl_slip_sat
        f = 1.0 + k_s * min(abs(slip), s_sat) / s_sat
    k_f = p.clutch.cl_fade
    if k_f != 0.0 and temp > p.clutch.cl_fade_onset:
        f *= max(1.0 - k_f * (temp - p.clutch.cl_fade_onset), F_MIN)
    return f


@component
def start(S, p):
    """(T = T_amb [degC], the loss booked so far [J], b [-], g / dt [K/J], whether the factor
    differs from 1 at all) at the start; the temperature statistics set to T_amb."""
    r, c = p.clutch.cl_th_res, p.clutch.cl_th_cap
    b = -math.expm1(-p.run.dt / (r * c))
    t0 = p.clutch.cl_t_amb
    S[S_CLUTCH_TEMP_MAX] = t0
    S[S_CLUTCH_TEMP_FINAL] = t0
    return t0, S[S_E_CLUTCH_LOSS], b, r * b / p.run.dt, p.clutch.cl_slip_gain != 0.0 or p.clutch.cl_fade != 0.0


@component
def heat(temp, booked, b, g_dt, S, p):
    """One exact step of the thermal node with the clutch loss booked since ``booked`` [J]
    (``g_dt`` = g / dt); returns (T [degC], the loss booked now [J])."""
    now = S[S_E_CLUTCH_LOSS]
    temp = temp + (p.clutch.cl_t_amb - temp) * b + g_dt * (now - booked)
    if temp > S[S_CLUTCH_TEMP_MAX]:
        S[S_CLUTCH_TEMP_MAX] = temp
    S[S_CLUTCH_TEMP_FINAL] = temp
    return temp, now


@component
def capacity(x, c_x, c_t, real, slip, temp, p):
    """The clutch's kinetic capacity [N m] at actuator position ``x`` [rad]: eq. (13), times the
    true plant's friction factor :func:`factor` when ``real`` (the nominal clutch: the curve
    alone, with no dependence on the slip)."""
    cap = clutch_capacity(x, c_x, c_t)
    if real:
        cap *= factor(slip, temp, p)
    return cap


@component
def warm(cs, b, g_dt, S, p):
    """:func:`heat` over the clutch's state record ``cs``: the state after, with the facings'
    temperature and the loss booked."""
    temp, booked = heat(cs.temp, cs.heat, b, g_dt, S, p)
    return ClutchState(cs.state, cs.pos, temp, booked)
