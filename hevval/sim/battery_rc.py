r"""RC battery with OCV hysteresis in the loop: the pack the HCU meets when it is not R-int.

.. math::

    U = V_{oc}(SOC) + h + v_1 + v_2 + R_0(SOC, \operatorname{sign} I)\, I, \qquad
    \tau_k \dot v_k = R_k(SOC, \operatorname{sign} I)\, I - v_k, \qquad
    \dot h = -\kappa |I| (h - H \operatorname{sign} I)

(eq. (8) with the RC branches of :mod:`hevval.models.battery` and a one-state hysteresis, the
physics of the emulated bench's :func:`hevval.emulate.battery.simulate_rc`).  Current and power
positive **charging**; volts, ohms, amperes, seconds, coulombs; ``kappa`` in 1/C, ``H`` in V.
``[battery] table`` holds V_oc and R_0, ``rc_table`` the R_k(SOC) columns, ``tau<k>_s`` the time
constants; ``hysteresis_V`` is H (0: off), ``hysteresis_rate_per_C`` kappa.  Without branches
and with H = 0 (the reference bus) :func:`step` is :func:`hevval.sim.battery.step` itself.

Why in the loop: the polarisation v_1 + v_2 + h moves the source voltage e = V_oc + h + v_1 + v_2
the HCU's power limits are computed from (:func:`power_limits`, with R_0: what the pack can give
*now*), so after a long discharge the pack's discharge limit is lower than at rest, as on a real
pack; a battery computed afterwards from the simulated power cannot change what the HCU did.

Discretisation (zero-order hold on the current).  The step's current I is held over the step;
the branches advance exactly for it, v_k <- a_k v_k + (1 - a_k) R_k I, a_k = exp(-dt / tau_k)
(no stiffness limit, the update of ``simulate_rc``), and h exactly,
h <- a_h h + (1 - a_h) H sign I, a_h = exp(-kappa |I| dt).  The terminal power is the exact
mean over the step of U(t) I: the branch voltage's step mean is
v_k,mean = beta_k v_k + (1 - beta_k) R_k I with beta_k = tau_k (1 - a_k) / dt, so
P = (e' + R' I) I with e' = V_oc + h + sum beta_k v_k and R' = R_0 + sum (1 - beta_k) R_k: the
quadratic (10) again, solved the same way (a discharge beyond e'^2 / 4R' is clipped).  h is taken
at the step's start (per step it moves a fraction kappa |I| dt < 1 % of its distance to +-H; its
mean would break the quadratic).  Using the step-start branch voltages instead (as ``simulate_rc`` does) differs by
(1 - beta_k)(R_k I - v_k), about R_k I dt / (2 tau_k): 0.03 V on a 100 A step, but it would leave
an O(dt / tau) hole in the energy balance, since no capacitor can store what a voltage held at
its start value delivers.

Energy (J, booked here from the branch's own quantities, :func:`hevval.sim.simulate.energy_balance`):
with the current held, v_k(t) = R_k I + d e^{-t / tau_k}, d = v_k(0) - R_k I, so the resistor's
loss int v_k^2 / R_k dt is a closed form of the step, and the loss plus the change of the
capacitor's energy C_k v_k^2 / 2 (C_k = tau_k / R_k) is int v_k I dt, the branch's part of the
terminal energy.  R_k, hence C_k, depends on SOC and the sign of the current (held over a step):
when a step's C_k differs from the last step's at the same (continuous) v_k, the capacitor's
energy C_k v_k^2 / 2 jumps with no current: the model with one tau_k and sign-dependent R_k is
not a passive circuit.  So three terms, each from the branch's state: the loss; the energy in
the capacitors now, sum C_k v_k^2 / 2 (a state, from zero at the start); and the sum of those
jumps, (C_k,new - C_k,old) v_k^2 / 2 at each step's start, a source (``e_batt_rc_switch``; on CTCBC
with the bench's pack +1.8 kJ against 97 kJ of branch loss and 0.7 kJ left in the capacitors,
about 13 kJ with charge resistances 60 % of the discharge ones).  The hysteresis takes h I dt
(the h that entered the terminal voltage): positive on average, h follows sign I.
"""

from __future__ import annotations

import math

from hevval.sim import battery
from hevval.sim._jit import component
from hevval.sim._records import BatteryState
from hevval.sim.layout import S_E_BATT_HYST, S_E_BATT_RC_LOSS, S_E_BATT_RC_STORE, S_E_BATT_RC_SWITCH
from hevval.sim.plant import battery_ocv, battery_resistance, interp1


@component
def coefficients(p):
    """(a_1, 1 - a_1, beta_1, a_2, 1 - a_2, beta_2) of the branches at the step ``p.run.dt``:
    a_k = exp(-dt / tau_k), beta_k = tau_k (1 - a_k) / dt (the step mean's weight of v_k)."""
    dt = p.run.dt
    om1 = -math.expm1(-dt / p.battery.tau1)
    om2 = -math.expm1(-dt / p.battery.tau2)
    return 1.0 - om1, om1, p.battery.tau1 * om1 / dt, 1.0 - om2, om2, p.battery.tau2 * om2 / dt


@component
def power_limits(soc, e_off, p, b_soc, b_ocv, b_rd, b_rc):
    """(e [V], R_0,dis, R_0,chg [ohm], P_dis, P_chg [W]): :func:`hevval.sim.battery.power_limits`
    of the source voltage e = V_oc(SOC) + ``e_off`` (e_off = h + v_1 + v_2 [V], zero for R-int)."""
    e = battery_ocv(soc, b_soc, b_ocv) + e_off
    r_d = battery_resistance(soc, -1.0, b_soc, b_rd, b_rc)
    r_c = battery_resistance(soc, 1.0, b_soc, b_rd, b_rc)
    p_dis, p_chg = battery.limits(e, r_d, r_c, soc, p)
    return e, r_d, r_c, p_dis, p_chg


@component
def _branch(v, i, r, a, om, tau, dt):
    """One branch over a step of held current ``i``: (v after [V], resistor loss [J], capacitor
    energy before and after [J], with this step's C = tau / r); exact for tau dv/dt = r i - v."""
    vinf = r * i
    d = v - vinf
    v1 = a * v + om * vinf
    loss = (vinf * vinf * dt + tau * om * d * (2.0 * vinf + 0.5 * d * (1.0 + a))) / r
    c = 0.5 * tau / r
    return v1, loss, c * v * v, c * v1 * v1


@component
def step(p_term, voc, r_d, r_c, soc, v1, v2, h, k, S, p, b_soc, b_ocv, rc_soc, rc_r1c, rc_r1d, rc_r2c, rc_r2d):
    """One step at terminal power ``p_term`` [W, + charging]: (I [A], U [V, the step's mean], the
    ohmic drop R_0 I [V], I_eff [A] (11), SOC after, V_oc [V] of the step, v_1, v_2, h after [V]).  ``voc``,
    ``r_d``, ``r_c`` are :func:`power_limits`' (e and R_0), ``k`` :func:`coefficients`; the
    branch and hysteresis energies go into ``S``."""
    n = p.battery.n_branches
    if n == 0.0 and p.battery.hyst_v == 0.0:  # R-int, eqs. (8)-(11)
        i_b, u_b, r_b, i_eff, soc = battery.step(p_term, voc, r_d, r_c, soc, p)
        return i_b, u_b, r_b * i_b, i_eff, soc, voc, v1, v2, h
    dt = p.run.dt
    a1, om1, be1, a2, om2, be2 = k
    ocv = battery_ocv(soc, b_soc, b_ocv)
    chg = p_term > 0.0
    r0 = r_c if chg else r_d
    r1 = 0.0
    r2 = 0.0
    if n >= 1.0:
        r1 = interp1(rc_soc, rc_r1c if chg else rc_r1d, soc)
    if n >= 2.0:
        r2 = interp1(rc_soc, rc_r2c if chg else rc_r2d, soc)
    e = ocv + h + be1 * v1 + be2 * v2
    r_e = r0 + (1.0 - be1) * r1 + (1.0 - be2) * r2
    i_b = (-e + math.sqrt(max(e * e + 4.0 * r_e * p_term, 0.0))) / (2.0 * r_e)
    u_b = e + r_e * i_b
    if n >= 1.0:
        v1, loss1, ec0, ec1 = _branch(v1, i_b, r1, a1, om1, p.battery.tau1, dt)
        if n >= 2.0:
            v2, loss2, ec02, ec12 = _branch(v2, i_b, r2, a2, om2, p.battery.tau2, dt)
            loss1 += loss2
            ec0 += ec02
            ec1 += ec12
        S[S_E_BATT_RC_LOSS] += loss1
        S[S_E_BATT_RC_SWITCH] += ec0 - S[S_E_BATT_RC_STORE]  # this step's C_k at the last step's end
        S[S_E_BATT_RC_STORE] = ec1
    S[S_E_BATT_HYST] += h * i_b * dt
    if i_b != 0.0:
        ah = math.exp(-p.battery.hyst_rate * abs(i_b) * dt)
        h = h * ah + (p.battery.hyst_v if i_b > 0.0 else -p.battery.hyst_v) * (1.0 - ah)
    i_eff = p.battery.eta_c * i_b if i_b > 0.0 else i_b
    soc += i_eff * dt / p.battery.capacity
    return i_b, u_b, r0 * i_b, i_eff, soc, ocv, v1, v2, h


@component
def limits(bs, p, b_soc, b_ocv, b_rd, b_rc):
    """:func:`power_limits` of the state ``bs`` (:class:`~hevval.sim._records.BatteryState`): the
    source voltage includes the hysteresis and the branch voltages."""
    return power_limits(bs.soc, bs.h + bs.v1 + bs.v2, p, b_soc, b_ocv, b_rd, b_rc)


@component
def advance(bs, p_term, voc, r_d, r_c, k, S, p, b_soc, b_ocv, rc_soc, rc_r1c, rc_r1d, rc_r2c, rc_r2d):
    """:func:`step` over the state record ``bs``: (state after, I [A], U [V], R_0 I [V], I_eff [A],
    V_oc [V])."""
    i_b, u_b, u_r, i_eff, soc, ocv, v1, v2, h = step(p_term, voc, r_d, r_c, bs.soc, bs.v1, bs.v2, bs.h, k, S, p,
                                                     b_soc, b_ocv, rc_soc, rc_r1c, rc_r1d, rc_r2c, rc_r2d)
    return BatteryState(soc, v1, v2, h), i_b, u_b, u_r, i_eff, ocv
