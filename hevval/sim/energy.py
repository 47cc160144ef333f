"""Energy book-keeping of one step, every flow from the component that makes it.

Mid-step speeds (x_k + x_k+1) / 2 make the discrete kinetic-energy change equal the work
of the step; the brake's work is its applied force times the distance, the road's the road
load (25), the engine's its own torque (2) times its speed and the fuel the map (3), so a
dynamics error opens the balance (:func:`hevval.sim.simulate.energy_balance`).  All in J.
"""

from __future__ import annotations

from hevval.sim._jit import component
from hevval.sim.layout import (S_E_AUX, S_E_BATT_CHEM, S_E_BATT_COULOMBIC, S_E_BATT_OHMIC, S_E_BATT_TERMINAL,
                               S_E_BRAKE, S_E_CLUTCH_LOSS, S_E_ENGINE_SHAFT, S_E_FD_LOSS, S_E_FUEL, S_E_GEAR_LOSS,
                               S_E_MOTOR_EL, S_E_MOTOR_MECH, S_E_ROAD, S_E_WHEEL, S_FUEL_KG)


@component
def book(S, p, mf, t_e, t_c, slipping, t_m, p_el, u_b, i_b, u_r, i_eff, voc, engaged, i_g, t_gi, t_go, t_w,
         f_b_app, f_rl, v0, v, w_e0, w_e, w_in0, w_in, r, rel_mid):
    """Add the step's energy flows into the accumulators ``S`` (:data:`hevval.sim.layout.STATS`).
    ``rel_mid`` [rad/s]: the compliant shaft's relative speed (:mod:`hevval.sim.shaft`), 0 when rigid:
    the final drive's output turns at V / r + rel_mid; the shaft books its own energy."""
    dt = p.run.dt
    v_mid = 0.5 * (v0 + v)
    we_mid = 0.5 * (w_e0 + w_e)
    wi_mid = 0.5 * (w_in0 + w_in)
    S[S_E_FUEL] += mf * p.engine.lhv * dt
    S[S_FUEL_KG] += mf * dt
    S[S_E_ENGINE_SHAFT] += t_e * we_mid * dt
    if slipping:
        S[S_E_CLUTCH_LOSS] += t_c * (we_mid - wi_mid) * dt
    S[S_E_MOTOR_MECH] += t_m * wi_mid * dt
    S[S_E_MOTOR_EL] += p_el * dt
    S[S_E_AUX] += p.battery.p_aux * dt
    S[S_E_BATT_TERMINAL] += u_b * i_b * dt
    S[S_E_BATT_OHMIC] += u_r * i_b * dt  # u_r = R_0 I, the ohmic drop [V]
    S[S_E_BATT_COULOMBIC] += voc * (i_b - i_eff) * dt
    S[S_E_BATT_CHEM] += voc * i_eff * dt
    if engaged:
        wo_mid = wi_mid / i_g
        S[S_E_GEAR_LOSS] += (t_gi * wi_mid - t_go * wo_mid) * dt
        S[S_E_FD_LOSS] += (t_go * wo_mid - t_w * (v_mid / r + rel_mid)) * dt
        S[S_E_WHEEL] += t_w * v_mid / r * dt
    S[S_E_BRAKE] += f_b_app * v_mid * dt  # the brake's own force, not Newton's remainder
    S[S_E_ROAD] += f_rl * v_mid * dt
