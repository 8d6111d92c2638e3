r"""Comparison estimators for the bending frequencies (DESIGN §3 "anchors to beat").

Both take the same bands as :class:`flv_ros.core.estimator.SubbandEstimator`, the same
high-pass for rigid-body removal, stream sample by sample and clip their estimates to
the bands, so the comparison is on the estimation principle alone.

1. :class:`FullbandRLSEstimator` -- one full-band, high-order forward linear predictor
   fitted by exponentially weighted RLS (Kumaresan-Tufts: an AR order P well above 2p
   moves the noise roots away from the unit circle and removes most of the white-noise
   bias of a minimal model).  After band-limiting (high-pass, low-pass at 1.3 max hi)
   and decimation by ``D``::

       x[m] = -sum_{k=1..P} a_k x[m-k] + e[m]

   The frequencies are the angles of the roots of A(z) = 1 + sum_k a_k z^-k: per band
   the upper-half-plane root whose angle lies in the band and which is nearest the unit
   circle (the sharpest spectral peak there).  Lock: the AR spectrum at that root's
   angle over the median of the AR spectrum on [0, pi] >= ``lock_db``; unlocked, the
   estimate holds.  (A minimal palindromic model, P = 2p with the roots on the unit
   circle by construction, is biased to the band edges by white noise: the
   errors-in-variables bias of LS.)

2. :class:`IpDFTEstimator` -- windowed interpolated DFT (Jacobsen's three-bin form
   with the exact Hann-window correction, Candan's approach): every ``hop`` s, the last
   ``window`` s of high-passed signal are Hann-windowed and transformed; in each band
   the peak bin ``k`` is refined by::

       delta = 2 Re[(X_{k-1} - X_{k+1}) / (2 X_k - X_{k-1} - X_{k+1})]
       omega_hat = 2 pi fs (k + delta) / N

   which is exact for one complex tone under the periodic Hann window (derivation in
   the test suite).  Lock: peak power over the median bin power of the spectrum >= ``lock_db``.
   Its resolution and lag are set by the window length.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import signal

from flv_ros.core.errors import InputError
from flv_ros.core.estimator import Band, EstimatorOutput
from flv_ros.core.reference_estimators.common import (
    Biquads,
    HannWindowEstimator,
    StreamingOutput,
    check_bands,
    highpass_sos,
)

__all__ = ["FullbandRLSEstimator", "IpDFTEstimator", "hann_three_bin_delta"]


class FullbandRLSEstimator(StreamingOutput):
    """Full-band high-order AR (RLS) estimator of ``len(bands)`` frequencies.

    Parameters
    ----------
    bands : sequence of Band
        Used for the band-limiting, the initial guess, the root choice and clipping.
    fs : float
        Sample rate, Hz.
    memory : float
        RLS exponential-forgetting time constant, s.
    order : int
        AR order P of the predictor.
    decimation : int or None
        Decimation before the regression; ``None``: so that the decimated rate is
        about 4x the highest band edge.
    roots_every : int
        Recompute the roots every this many decimated samples.
    lock_db : float
        AR spectral peak over its median for lock, dB.
    """

    def __init__(
        self,
        bands: Sequence[Band],
        fs: float = 500.0,
        *,
        memory: float = 2.0,
        order: int = 16,
        decimation: int | None = None,
        roots_every: int = 4,
        highpass: float | None = None,
        delta0: float = 1e4,
        lock_db: float = 10.0,
    ) -> None:
        self.bands = check_bands(bands, fs)
        self.fs = float(fs)
        self.p = len(self.bands)
        self.order = int(order)
        if self.order < 2 * self.p:
            raise InputError(f"order must be >= {2 * self.p}, got {order}", source="order")
        top = max(b.hi for b in self.bands)
        if decimation is None:
            decimation = max(1, int(2.0 * math.pi * fs // (4.0 * top)))
        self.decimation = int(decimation)
        self.fs_d = self.fs / self.decimation
        self.lam = math.exp(-1.0 / (memory * self.fs_d))
        self.roots_every = int(roots_every)
        self.delta0 = float(delta0)
        self.lock_db = float(lock_db)
        sos_hp = highpass_sos(self.bands, fs, highpass)
        sos_lp = signal.butter(4, min(1.3 * top / (math.pi * fs), 0.95), output="sos")
        sos = sos_lp if sos_hp is None else np.vstack([sos_hp, sos_lp])
        self._filt = Biquads(sos)
        self._grid = np.exp(-1j * np.outer(np.linspace(0.0, math.pi, 256),
                                           np.arange(self.order + 1)))
        self.reset()

    def reset(self) -> None:
        self._x = np.zeros(self.order)  # x[m-1], ..., x[m-P]
        self._a = np.zeros(self.order)
        self._P = self.delta0 * np.eye(self.order)
        self._reset_stream()

    def update(self, q: float, delta: float | None = None) -> EstimatorOutput:
        """Process one sample (non-finite samples are rejected, as in the sub-band one)."""
        y = self._decimated(q)
        if y is None:
            return self._out
        phi = -self._x
        Pphi = self._P @ phi
        gain = Pphi / (self.lam + phi @ Pphi)
        self._a = self._a + gain * (y - self._a @ phi)
        self._P = (self._P - np.outer(gain, Pphi)) / self.lam
        self._x = np.concatenate(([y], self._x[:-1]))
        self._m += 1
        if self._m % self.roots_every == 0 and self._m > self.order:
            self._frequencies()
            self._publish()
        return self._out

    def _frequencies(self) -> None:
        """Per band the in-band root nearest the unit circle (module docstring)."""
        coef = np.concatenate(([1.0], self._a))
        roots = np.roots(coef)
        ang = np.angle(roots)
        psd = 1.0 / np.maximum(np.abs(self._grid @ coef) ** 2, 1e-300)
        floor = float(np.median(psd))
        for j, b in enumerate(self.bands):
            w = ang * self.fs_d
            inside = np.flatnonzero((w >= b.lo) & (w <= b.hi))
            if inside.size == 0:
                self._lock[j], self._snr[j] = False, 0.0
                continue
            k = inside[int(np.argmax(np.abs(roots[inside])))]
            e = np.exp(-1j * ang[k] * np.arange(coef.size))
            peak = 1.0 / max(abs(e @ coef) ** 2, 1e-300)
            self._snr[j] = 10.0 * math.log10(peak / floor + 1e-300)
            self._lock[j] = self._snr[j] >= self.lock_db
            if self._lock[j]:
                self._omega[j] = float(w[k])


def hann_three_bin_delta(xm1: complex, x0: complex, xp1: complex) -> float:
    """Fractional-bin offset of a tone from three periodic-Hann DFT bins (exact, 1 tone)."""
    den = 2.0 * x0 - xm1 - xp1
    if den == 0:
        return 0.0
    return float(2.0 * ((xm1 - xp1) / den).real)


class IpDFTEstimator(HannWindowEstimator):
    """Windowed interpolated-DFT estimator, Hann window, three-bin Jacobsen/Candan form.

    Parameters
    ----------
    bands : sequence of Band
    fs : float
        Sample rate, Hz.
    window : float
        DFT window length, s.
    hop : float
        Time between DFTs, s.
    lock_db : float
        Peak-to-median power ratio needed for lock, dB.
    """

    def __init__(
        self,
        bands: Sequence[Band],
        fs: float = 500.0,
        *,
        window: float = 2.0,
        hop: float = 0.02,
        lock_db: float = 15.0,
        highpass: float | None = None,
    ) -> None:
        self._init_window(bands, fs, window, hop, highpass)
        self.lock_db = float(lock_db)
        bin_w = self.bin_w
        self._kranges = [
            (max(1, int(math.floor(b.lo / bin_w))), int(math.ceil(b.hi / bin_w)))
            for b in self.bands
        ]
        self.reset()

    def _analyse(self) -> None:
        seg = np.roll(self._buf, -self._pos) * self._hann
        spec = np.fft.rfft(seg)
        power = np.abs(spec) ** 2
        floor = float(np.median(power)) + 1e-300  # noise floor: median over all bins
        for j, (b, (k0, k1)) in enumerate(zip(self.bands, self._kranges, strict=True)):
            k1 = min(k1, spec.size - 2)
            if k1 <= k0:
                continue
            k = k0 + int(np.argmax(power[k0 : k1 + 1]))
            k = min(max(k, 1), spec.size - 2)
            med = floor
            snr = 10.0 * math.log10(power[k] / med + 1e-300)
            self._snr[j] = snr
            self._lock[j] = snr >= self.lock_db
            d = hann_three_bin_delta(spec[k - 1], spec[k], spec[k + 1])
            d = max(-1.0, min(1.0, d))
            # Hann coherent gain 0.5: |X_k| ~ A N / 4 at the peak (before the scallop)
            self._amp[j] = 4.0 * abs(spec[k]) / self.n_win
            if self._lock[j]:
                self._omega[j] = min(max((k + d) * self.bin_w, b.lo), b.hi)
