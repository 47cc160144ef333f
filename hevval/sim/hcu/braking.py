"""The HCU's brake blending (paper section 3.1.2): regeneration first, the mechanical brake for the rest."""

from __future__ import annotations

from hevval.sim._jit import component
from hevval.sim.hcu.modes import REGEN
from hevval.sim.states import ENGAGED


@component
def blend(mode, accel, brake, v, t_m_tgt, t_m_lo, amt_state, shift_phase, i_g, eta_g, p):
    """(motor target [N m], mechanical brake torque at the wheels [N m]).  In REGEN the brake
    pedal's demand plus the coast regeneration is asked of the motor within its battery-limited
    range ``t_m_lo`` (gear engaged, outside shift phases A and B, above 1 m/s), the mechanical
    brake taking the rest; with the accelerator released otherwise, the pedal's brake demand
    goes to the mechanical brake alone.  ``i_g``, ``eta_g``: the gear the driver feels."""
    brake_wheel = 0.0
    i0, eta0 = p.driveline.i0, p.driveline.eta0
    if mode == REGEN:
        i_tot = i_g * i0
        b_dem = brake * p.body.brake_max + p.hcu.coast_regen * i_tot / (eta_g * eta0)
        if amt_state == ENGAGED and (shift_phase == 0 or shift_phase == 3) and v > 1.0:
            t_regen = -b_dem * eta_g * eta0 / i_tot
            t_m_tgt = max(t_regen, t_m_lo)
            brake_wheel = b_dem + t_m_tgt * i_tot / (eta_g * eta0)
        else:
            brake_wheel = brake * p.body.brake_max
        brake_wheel = max(brake_wheel, 0.0)
    if accel <= 0.0 and mode != REGEN:
        brake_wheel = brake * p.body.brake_max
    return t_m_tgt, brake_wheel
