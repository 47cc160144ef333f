r"""The measured output-shaft torque of a real driveline: a compliant shaft
and engine firing pulsation, both absent from the rigid-shaft model.

* **Torsional compliance.** The driveshaft, axle and tyres form a spring
  between gearbox and vehicle; a torque flange on the output shaft sees the
  shaft torque ring at the first torsional mode after every torque change.
  Modelled as :math:`\ddot T + 2\zeta\omega_n \dot T + \omega_n^2 T = \omega_n^2 T_{rigid}`
  (unit static gain, so mean torque and cycle energy are unchanged), with a
  bus-typical first mode of a few hertz and light damping.
* **Firing ripple.** A four-stroke six-cylinder engine fires three times per
  revolution; what passes the flywheel and clutch damper is a torque
  pulsation :math:`a\, T_e \sin(3\theta_e)` while the clutch transmits.  It is
  evaluated at the flange's own sample instants, so an un-filtered DAQ
  aliases it exactly as a real one does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Driveline:
    mode_hz: float = 4.0  # first torsional mode [Hz]
    damping: float = 0.2  # zeta
    ripple: float = 0.04  # a: ripple amplitude as a share of engine torque
    firings_per_rev: float = 3.0  # 6 cylinders, four-stroke


def compliant_torque(t, torque, d: Driveline) -> np.ndarray:
    """Shaft torque [N m] of the second-order torsional mode driven by the rigid-model torque.

    Exact zero-order-hold discretisation on the uniform grid ``t`` [s].
    """
    from scipy.signal import cont2discrete, lfilter

    t = np.asarray(t, dtype=float)
    u = np.asarray(torque, dtype=float)
    wn = 2 * np.pi * d.mode_hz
    dt = float(t[1] - t[0])
    num, den, _ = cont2discrete(([wn * wn], [1.0, 2 * d.damping * wn, wn * wn]), dt, method="zoh")
    num = np.ravel(num)
    # start at rest at the initial torque
    from scipy.signal import lfilter_zi

    zi = lfilter_zi(num, den) * u[0]
    y, _ = lfilter(num, den, u, zi=zi)
    return y


def crank_angle(t, engine_speed) -> np.ndarray:
    """Crank angle [rad] by integrating engine speed [rad/s] (trapezoidal)."""
    t = np.asarray(t, dtype=float)
    w = np.asarray(engine_speed, dtype=float)
    return np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(t))])


def firing_ripple(theta, engine_torque, transmitting, d: Driveline) -> np.ndarray:
    """Ripple torque [N m] at the output shaft's input side: a T_e sin(firings theta) while transmitting."""
    return np.where(transmitting, d.ripple * np.abs(engine_torque) * np.sin(d.firings_per_rev * theta), 0.0)
