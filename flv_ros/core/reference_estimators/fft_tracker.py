r"""Windowed-FFT peak tracker of the kind PX4 (``gyro_fft``) and ArduPilot (in-flight FFT,
dynamic harmonic notch) fly.

Every ``hop`` s the last ``window`` s of the high-passed rate are Hann-windowed and
transformed (N points).  With P_k = |X_k|^2 and the noise floor the median of P over
all bins, the peaks are the local maxima P_k > P_{k-1}, P_k >= P_{k+1} with
SNR_k = 10 log10(P_k / median) above ``keep_db``; each band takes its largest peak.  The
peak is refined with the three-bin Hann interpolation (exact for one tone,
:func:`flv_ros.core.reference_estimators.classic.hann_three_bin_delta`)::

    omega = 2 pi fs (k + delta) / N
    delta = 2 Re[(X_{k-1} - X_{k+1}) / (2 X_k - X_{k-1} - X_{k+1})]

SNR gating with hysteresis (DESIGN §3: acquire >= 15 dB, keep >= 5 dB): an unlocked band
locks when its peak reaches ``acquire_db`` and unlocks when it falls below ``keep_db``;
the published frequency is the median of the last three locked frames (both autopilots
median-filter the peak), held while unlocked.  Unlike :class:`IpDFTEstimator` (one
argmax per band, one threshold), the peaks are found in the whole spectrum first.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from flv_ros.core.estimator import Band
from flv_ros.core.reference_estimators.classic import hann_three_bin_delta
from flv_ros.core.reference_estimators.common import HannWindowEstimator

__all__ = ["FFTPeakTracker"]


class FFTPeakTracker(HannWindowEstimator):
    """PX4/ArduPilot-style FFT peak tracker (module docstring).

    Parameters
    ----------
    bands : sequence of Band
    fs : float
        Sample rate, Hz.
    window, hop : float
        FFT window and hop, s.
    acquire_db, keep_db : float
        Peak SNR to lock and to stay locked, dB.
    """

    def __init__(self, bands: Sequence[Band], fs: float = 500.0, *, window: float = 2.048,
                 hop: float = 0.064, acquire_db: float = 15.0, keep_db: float = 5.0,
                 highpass: float | None = None) -> None:
        self._init_window(bands, fs, window, hop, highpass)
        self.acquire_db, self.keep_db = float(acquire_db), float(keep_db)
        self.reset()

    def reset(self) -> None:
        super().reset()
        self._hist: list[list[float]] = [[] for _ in self.bands]

    def _analyse(self) -> None:
        spec = np.fft.rfft(np.roll(self._buf, -self._pos) * self._hann)
        P = np.abs(spec) ** 2
        floor = float(np.median(P)) + 1e-300
        k = np.arange(1, P.size - 1)
        peaks = k[(P[k] > P[k - 1]) & (P[k] >= P[k + 1])]
        snr = 10.0 * np.log10(P[peaks] / floor + 1e-300)
        peaks, snr = peaks[snr >= self.keep_db], snr[snr >= self.keep_db]
        for j, b in enumerate(self.bands):
            w = peaks * self.bin_w
            inside = np.flatnonzero((w >= b.lo - self.bin_w) & (w <= b.hi + self.bin_w))
            if inside.size == 0:
                self._lock[j], self._snr[j] = False, 0.0
                continue
            i = inside[int(np.argmax(snr[inside]))]
            kk, s = int(peaks[i]), float(snr[i])
            self._snr[j] = s
            self._lock[j] = s >= (self.keep_db if self._lock[j] else self.acquire_db)
            if not self._lock[j]:
                continue
            d = max(-1.0, min(1.0, hann_three_bin_delta(spec[kk - 1], spec[kk], spec[kk + 1])))
            om = min(max((kk + d) * self.bin_w, b.lo), b.hi)
            self._amp[j] = 4.0 * abs(spec[kk]) / self.n_win
            self._hist[j] = (self._hist[j] + [om])[-3:]
            self._omega[j] = float(np.median(self._hist[j]))
