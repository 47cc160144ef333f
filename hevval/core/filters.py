r"""Signal conditioning shared by checks and drivability metrics.

Zero-phase low-pass filtering
-----------------------------
The paper filters vehicle speed with a Butterworth low-pass before
differentiating it.  Run forward and backward (as ``filtfilt`` does), a
Butterworth of order N obtained by the bilinear transform has the real,
zero-phase frequency response

.. math::

    G(f) = |H(e^{j 2\pi f/f_s})|^2 = \frac{1}{1 + \left(\tan(\pi f/f_s) / \tan(\pi f_d/f_s)\right)^{2N}},

where :math:`f_d` is the design frequency.  Forward-backward filtering squares
the single-pass magnitude, so a filter designed at the stated cutoff would be
-6 dB there; hevval places :math:`f_d` such that :math:`G = 1/\sqrt 2`
(-3 dB) exactly at the stated cutoff :math:`f_c`:
:math:`\tan(\pi f_d/f_s) = \tan(\pi f_c/f_s) / (\sqrt 2 - 1)^{1/(2N)}`.

:func:`lowpass` applies :math:`G` in the frequency domain to the signal padded
at both ends by odd reflection (as ``scipy.signal.filtfilt`` pads), so the
result equals forward-backward IIR filtering up to edge transients, in one
FFT, and without importing ``scipy.signal`` (which alone costs more than half
a second of start-up).
"""

from __future__ import annotations

import numpy as np


def zero_phase_design_cutoff(cutoff: float, order: int, rate: float) -> float:
    """Design frequency f_d [Hz] whose forward-backward Butterworth response is -3 dB at ``cutoff`` [Hz]."""
    w = np.tan(np.pi * cutoff / rate) / (np.sqrt(2.0) - 1.0) ** (1.0 / (2 * order))
    return float(np.arctan(w) * rate / np.pi)


def zero_phase_gain(f, rate: float, cutoff: float, order: int = 4) -> np.ndarray:
    """Gain G(f) of the zero-phase Butterworth low-pass at frequencies ``f`` [Hz] (see module doc)."""
    wd = np.tan(np.pi * zero_phase_design_cutoff(cutoff, order, rate) / rate)
    ratio = np.tan(np.pi * np.clip(np.asarray(f, dtype=float), 0, rate / 2 * (1 - 1e-12)) / rate) / wd
    return 1.0 / (1.0 + ratio ** (2 * order))


def lowpass(x, rate: float, cutoff: float, order: int = 4) -> np.ndarray:
    """Zero-phase Butterworth low-pass of ``x`` sampled at ``rate`` [Hz]; -3 dB at ``cutoff`` [Hz].

    Zero phase means filtered acceleration lines up in time with the gear
    shift that caused it.  ``order`` is the order of the single-pass design.
    """
    x = np.asarray(x, dtype=float)
    if not 0 < cutoff < rate / 2:
        raise ValueError(f"cutoff {cutoff} Hz must lie between 0 and the Nyquist frequency {rate / 2} Hz")
    n = x.size
    if n < 2:
        return x.copy()
    # odd reflection keeps value and slope continuous at the ends; pad long enough for
    # the impulse response (a few periods of the cutoff) to die out
    pad = min(n - 1, int(np.ceil(4 * rate / cutoff)) + 3 * (2 * order + 1))
    left = 2 * x[0] - x[pad:0:-1]
    right = 2 * x[-1] - x[-2:-pad - 2:-1]
    padded = np.concatenate([left, x, right])
    m = padded.size
    nfft = 1 << int(np.ceil(np.log2(2 * m)))  # zero padding beyond 2m: no wrap-around
    spectrum = np.fft.rfft(padded - padded.mean(), nfft)
    gain = zero_phase_gain(np.fft.rfftfreq(nfft, 1.0 / rate), rate, cutoff, order)
    y = np.fft.irfft(spectrum * gain, nfft)[:m] + padded.mean()
    return y[pad:pad + n]


def derivative(x, rate: float, cutoff: float | None = None, order: int = 4) -> np.ndarray:
    """d x / dt [unit/s] by central differences, after :func:`lowpass` if ``cutoff`` is given."""
    x = np.asarray(x, dtype=float)
    if cutoff is not None:
        x = lowpass(x, rate, cutoff, order)
    return np.gradient(x, 1.0 / rate)
