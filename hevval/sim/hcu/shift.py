"""Shift map: upshift and downshift lines over input-shaft speed and demand.

A regulated map in the spirit of the paper's Fig. 7: for an accelerator
(demand) position p, the AMT upshifts when the input-shaft speed exceeds
n_up(p) and downshifts below n_down(p), both interpolated in the ``[shift]``
table of ``vehicle.toml``.  Over vehicle speed the lines of gear g are
V = n r / (i_g i_0).  Hysteresis comes from the gap n_up > n_down (an
upshift is refused when it would land below n_down with a 10 % margin) and
from the minimum interval between shifts (handled by the caller).
"""

from __future__ import annotations

from hevval.sim._jit import kernel
from hevval.sim.plant import interp1


@kernel
def shift_decision(gear, w_in, pedal, sh_p, sh_up, sh_dn, ratios, w_emax):
    """Gear [1..N] the map asks for from ``gear`` at input speed ``w_in`` [rad/s] and pedal 0..1."""
    n = ratios.shape[0]
    up = interp1(sh_p, sh_up, pedal)
    dn = interp1(sh_p, sh_dn, pedal)
    if gear < n:
        w_next = w_in * ratios[gear] / ratios[gear - 1]
        if (w_in > up or w_in > 0.95 * w_emax) and w_next > 1.1 * dn:
            return gear + 1
    if gear > 1 and w_in < dn:
        w_prev = w_in * ratios[gear - 2] / ratios[gear - 1]
        if w_prev < 0.9 * up:
            return gear - 1
    return gear
