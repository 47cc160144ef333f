"""Signal conditioning shared by checks and drivability metrics."""

from __future__ import annotations

import numpy as np


def lowpass(x, rate: float, cutoff: float, order: int = 4) -> np.ndarray:
    """Zero-phase Butterworth low-pass of ``x`` sampled at ``rate`` [Hz], ``cutoff`` [Hz].

    Forward-backward filtering (``sosfiltfilt``) cancels the phase lag, so
    filtered acceleration lines up in time with the gear shift that caused it.
    It also squares the magnitude response, so a Butterworth designed at
    ``cutoff`` would be -6 dB there; the design frequency is raised to
    ``cutoff / (sqrt(2) - 1)^(1/(2 order))`` so that the *zero-phase* filter is
    -3 dB at ``cutoff``, which is what the stated cutoff means in a report.
    """
    from scipy.signal import butter, sosfiltfilt

    x = np.asarray(x, dtype=float)
    design = zero_phase_design_cutoff(cutoff, order)
    if not 0 < cutoff or not design < rate / 2:
        raise ValueError(f"cutoff {cutoff} Hz must lie between 0 and about 0.45 x the Nyquist frequency {rate / 2} Hz")
    sos = butter(order, design, btype="low", fs=rate, output="sos")
    padlen = min(3 * (2 * len(sos) + 1), x.size - 1)
    return sosfiltfilt(sos, x, padlen=padlen)


def zero_phase_design_cutoff(cutoff: float, order: int) -> float:
    """Single-pass Butterworth design frequency [Hz] whose forward-backward
    response is -3 dB at ``cutoff`` [Hz]: |H|^2 = 1/sqrt(2) there."""
    return cutoff / (np.sqrt(2.0) - 1.0) ** (1.0 / (2 * order))


def derivative(x, rate: float, cutoff: float | None = None, order: int = 4) -> np.ndarray:
    """d x / dt [unit/s] by central differences, after :func:`lowpass` if ``cutoff`` is given."""
    x = np.asarray(x, dtype=float)
    if cutoff is not None:
        x = lowpass(x, rate, cutoff, order)
    return np.gradient(x, 1.0 / rate)
