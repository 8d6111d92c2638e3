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

import math
from collections.abc import Sequence

import numpy as np

from flv_ros.core.estimator import Band, EstimatorOutput
from flv_ros.core.reference_estimators.classic import (
    _Biquads,
    _check,
    _freeze,
    _hp_sos,
    hann_three_bin_delta,
)

__all__ = ["FFTPeakTracker"]


class FFTPeakTracker:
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
        self.bands = _check(bands, fs)
        self.fs = float(fs)
        self.n_win = int(round(window * fs))
        self.n_hop = max(1, int(round(hop * fs)))
        self.acquire_db, self.keep_db = float(acquire_db), float(keep_db)
        self._filt = _Biquads(_hp_sos(self.bands, fs, highpass))
        self._hann = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(self.n_win) / self.n_win)
        self.bin_w = 2.0 * math.pi * fs / self.n_win
        self.reset()

    def reset(self) -> None:
        p = len(self.bands)
        self._filt.reset()
        self._buf = np.zeros(self.n_win)
        self._pos = 0
        self._count = 0
        self._rejected = 0
        self._hist: list[list[float]] = [[] for _ in range(p)]
        self._omega = [b.nominal for b in self.bands]
        self._amp = [0.0] * p
        self._lock = [False] * p
        self._snr = [0.0] * p
        self._out = _freeze(self._omega, self._amp, self._lock, self._snr, 0)

    def update(self, q: float, delta: float | None = None) -> EstimatorOutput:
        """Process one sample (non-finite samples are rejected)."""
        x = float(q)
        if not math.isfinite(x):
            self._rejected += 1
            self._out = _freeze(self._omega, self._amp, self._lock, self._snr, self._rejected)
            return self._out
        self._buf[self._pos] = self._filt(x)
        self._pos = (self._pos + 1) % self.n_win
        self._count += 1
        if self._count >= self.n_win and self._count % self.n_hop == 0:
            self._analyse()
            self._out = _freeze(self._omega, self._amp, self._lock, self._snr, self._rejected)
        return self._out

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
