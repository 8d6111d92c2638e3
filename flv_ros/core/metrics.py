"""Numbers the project is measured by (DESIGN §7), computed from plant truth.

Bending content of a signal x for mode j: the RMS of x after a zero-phase band-pass
(Butterworth, order 2 per pass, forward-backward with ``scipy.signal.sosfiltfilt``) over
[0.85 w_j, 1.15 w_j], w_j the mean true modal frequency over the window, taken over the
window after the settle time.  Suppression: 20 log10(content_with / content_without).

The q_T that is scored is the plant-truth total rate of Eq. (3), what the INS would read
without noise, bias, quantization or latency (:func:`plant_rate`)::

    q_T = q_r - q_b,   q_b = sum_j sigma_j g_j'

not the measured INS rate: the sensor noise in the band would otherwise set a floor on
the suppression that has nothing to do with the vehicle's vibration.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

BAND_HALF_WIDTH = 0.15


def plant_rate(q_r: np.ndarray, q_b: np.ndarray) -> np.ndarray:
    """Plant-truth total rate q_T = q_r - q_b (Eq. 3 without sensor errors), elementwise."""
    return q_r - q_b


def band_pass(x: np.ndarray, *, fs: float, omega: float,
              half_width: float = BAND_HALF_WIDTH) -> np.ndarray:
    """``x`` through the zero-phase band-pass of the metric around ``omega`` (rad/s)."""
    lo = omega * (1.0 - half_width) / (2.0 * np.pi)
    hi = omega * (1.0 + half_width) / (2.0 * np.pi)
    nyq = 0.5 * fs
    if hi >= nyq:
        hi = 0.99 * nyq
    sos = signal.butter(2, [lo, hi], btype="bandpass", fs=fs, output="sos")
    return signal.sosfiltfilt(sos, np.asarray(x, dtype=float))


def band_rms(
    x: np.ndarray, *, fs: float, omega: float, start_index: int = 0,
    half_width: float = BAND_HALF_WIDTH,
) -> float:
    """RMS of ``x`` band-passed around ``omega`` (rad/s), from ``start_index`` on."""
    w = band_pass(x, fs=fs, omega=omega, half_width=half_width)[start_index:]
    return float(np.sqrt(np.mean(w * w))) if w.size else float("nan")


def bending_content(
    x: np.ndarray, omega_true: np.ndarray, *, fs: float, start_index: int = 0
) -> list[float]:
    """Bending content per mode; ``omega_true`` is (n, 3) over the same samples."""
    mean_omega = np.mean(omega_true[start_index:], axis=0)
    return [band_rms(x, fs=fs, omega=float(w), start_index=start_index) for w in mean_omega]


def suppression_db(with_control: float, without: float) -> float:
    """20 log10(with / without): negative = reduced."""
    return float(20.0 * np.log10(with_control / without))
