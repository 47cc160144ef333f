"""Automated manual transmission: torque (16) and speed (17) through the
engaged gear.  Gear 0 is neutral; gears 1..N index ``AmtParams.ratios``.

Units: torque [N m], speed [rad/s].  Losses follow the direction of power
flow: driving, T_o = i_g eta_g T_i; dragging (T_i < 0), T_o = i_g T_i / eta_g.
"""

from __future__ import annotations

import numpy as np

from hevval.models.params import AmtParams


def _gear_index(gear, p: AmtParams) -> tuple[np.ndarray, np.ndarray]:
    g = np.rint(np.asarray(gear, dtype=float)).astype(int)
    engaged = (g >= 1) & (g <= p.n_gears)
    return np.clip(g, 1, p.n_gears) - 1, engaged


def ratio(gear, p: AmtParams) -> np.ndarray:
    """i_g of ``gear`` (0 in neutral)."""
    idx, engaged = _gear_index(gear, p)
    return np.where(engaged, p.ratios[idx], 0.0)


def output_torque(input_torque, gear, p: AmtParams) -> np.ndarray:
    """Output-shaft torque T_t,o from input-shaft torque T_t,i, eq. (16); zero in neutral."""
    idx, engaged = _gear_index(gear, p)
    ti = np.asarray(input_torque, dtype=float)
    i_g, eta = p.ratios[idx], p.efficiencies[idx]
    to = np.where(ti >= 0, i_g * eta * ti, i_g * ti / eta)
    return np.where(engaged, to, 0.0)


def input_speed(output_speed, gear, p: AmtParams) -> np.ndarray:
    """Input-shaft speed w_t,i = i_g w_t,o of the engaged gear, eq. (17); NaN in neutral."""
    r = ratio(gear, p)
    return np.where(r > 0, r * np.asarray(output_speed, dtype=float), np.nan)
