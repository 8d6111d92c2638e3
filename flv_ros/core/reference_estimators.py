r"""Comparison estimators for the bending frequencies (DESIGN §3 "anchors to beat").

Both take the same bands as :class:`flv_ros.core.estimator.SubbandEstimator`, the same
high-pass for rigid-body removal, stream sample by sample and clip their estimates to
the bands, so the comparison is on the estimation principle alone.

1. :class:`FullbandRLSEstimator` -- one full-band linear-prediction model of the sum of
   ``p`` real sinusoids, fitted by exponentially weighted RLS.  A sum of ``p`` real
   sinusoids obeys ``A(z) x = 0`` with the palindromic polynomial
   ``A(z) = prod_k (1 - 2 cos(w_k) z^-1 + z^-2) = 1 + a_1 z^-1 + ... + a_p z^-p + ...
   + a_1 z^-(2p-1) + z^-2p``, so, after band-limiting (high-pass, low-pass at 1.3 max
   hi) and decimation by ``D`` (for conditioning)::

       x[m] + x[m-2p] = -sum_{k<p} a_k (x[m-k] + x[m-2p+k]) - a_p x[m-p] + e[m]

   is a linear regression in the ``p`` unknowns ``a``, solved by RLS with forgetting
   factor ``lambda`` (time constant ``memory`` s).  The frequencies are the angles of
   the roots of ``A(z)`` (``w = arccos(-r/2)`` from the roots of the degree-p
   polynomial in ``z + 1/z``), sorted and clipped to the bands.  This is the classical
   full-band approach; with white noise the LS fit is biased toward the spectral
   centre of mass at low SNR and couples the modes.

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
from flv_ros.core.subband.bank import cascade

__all__ = ["FullbandRLSEstimator", "IpDFTEstimator", "hann_three_bin_delta"]


def _hp_sos(bands: Sequence[Band], fs: float, highpass: float | None) -> np.ndarray | None:
    hp = 0.5 * min(b.lo for b in bands) if highpass is None else float(highpass)
    if hp <= 0:
        return None
    return signal.butter(2, hp / (math.pi * fs), btype="highpass", output="sos")


def _check(bands: Sequence[Band], fs: float) -> tuple[Band, ...]:
    bands = tuple(bands)
    if not bands or not all(isinstance(b, Band) for b in bands):
        raise InputError("need a non-empty sequence of Band", source="bands")
    if not fs > 0:
        raise InputError("fs must be positive", source="fs")
    return bands


class _Biquads:
    """Streaming real SOS filter (DF-II transposed), deterministic Python floats."""

    def __init__(self, sos: np.ndarray | None):
        self.sec = [] if sos is None else [
            (float(s[0]), float(s[1]), float(s[2]), float(s[4]), float(s[5])) for s in sos
        ]
        self.reset()

    def reset(self) -> None:
        self.st = [0.0] * (2 * len(self.sec))

    def __call__(self, x: float) -> float:
        return cascade(self.sec, self.st, x)  # the same DF-II loop, on real data


def _freeze(omega, amp, lock, snr, rejected) -> EstimatorOutput:
    arrays = (np.array(omega, dtype=float), np.array(amp, dtype=float),
              np.array(lock, dtype=bool), np.array(snr, dtype=float))
    for a in arrays:
        a.flags.writeable = False
    return EstimatorOutput(*arrays, rejected=rejected)


class FullbandRLSEstimator:
    """Full-band RLS linear-prediction estimator of ``len(bands)`` frequencies.

    Parameters
    ----------
    bands : sequence of Band
        Used for the band-limiting, the initial guess and clipping.
    fs : float
        Sample rate, Hz.
    memory : float
        RLS exponential-forgetting time constant, s.
    decimation : int or None
        Decimation before the regression; ``None``: so that the decimated rate is
        about 4x the highest band edge.
    roots_every : int
        Recompute the roots every this many decimated samples.
    """

    def __init__(
        self,
        bands: Sequence[Band],
        fs: float = 500.0,
        *,
        memory: float = 0.5,
        decimation: int | None = None,
        roots_every: int = 2,
        highpass: float | None = None,
        delta0: float = 1e8,
    ) -> None:
        self.bands = _check(bands, fs)
        self.fs = float(fs)
        self.p = len(self.bands)
        top = max(b.hi for b in self.bands)
        if decimation is None:
            decimation = max(1, int(2.0 * math.pi * fs // (4.0 * top)))
        self.decimation = int(decimation)
        self.fs_d = self.fs / self.decimation
        self.lam = math.exp(-1.0 / (memory * self.fs_d))
        self.roots_every = int(roots_every)
        self.delta0 = float(delta0)
        sos_hp = _hp_sos(self.bands, fs, highpass)
        sos_lp = signal.butter(4, min(1.3 * top / (math.pi * fs), 0.95), output="sos")
        sos = sos_lp if sos_hp is None else np.vstack([sos_hp, sos_lp])
        self._filt = _Biquads(sos)
        self.reset()

    def reset(self) -> None:
        p = self.p
        self._filt.reset()
        self._x = [0.0] * (2 * p + 1)  # x[m], x[m-1], ..., x[m-2p]
        # initial parameters from the nominal frequencies
        w = [b.nominal / self.fs_d for b in self.bands]
        poly = np.array([1.0])
        for wk in w:
            poly = np.convolve(poly, [1.0, -2.0 * math.cos(wk), 1.0])
        self._a = [float(v) for v in poly[1 : p + 1]]
        self._P = [[self.delta0 if i == j else 0.0 for j in range(p)] for i in range(p)]
        self._omega = [b.nominal for b in self.bands]
        self._n = 0
        self._m = 0
        self._rejected = 0
        self._out = _freeze(self._omega, [0.0] * p, [False] * p, [0.0] * p, 0)

    def update(self, q: float, delta: float | None = None) -> EstimatorOutput:
        """Process one sample (non-finite samples are rejected, as in the sub-band one)."""
        x = float(q)
        if not math.isfinite(x):
            self._rejected += 1
            self._out = _freeze(self._omega, [0.0] * self.p, [True] * self.p,
                                [0.0] * self.p, self._rejected)
            return self._out
        y = self._filt(x)
        self._n += 1
        if self._n % self.decimation:
            return self._out
        xs = self._x
        xs.pop()
        xs.insert(0, y)
        p = self.p
        # regression: target t = x[m] + x[m-2p], regressors phi_k
        target = xs[0] + xs[2 * p]
        phi = [-(xs[k] + xs[2 * p - k]) for k in range(1, p)] + [-xs[p]]
        a, P, lam = self._a, self._P, self.lam
        Pphi = [sum(P[i][j] * phi[j] for j in range(p)) for i in range(p)]
        denom = lam + sum(phi[i] * Pphi[i] for i in range(p))
        gain = [v / denom for v in Pphi]
        err = target - sum(a[i] * phi[i] for i in range(p))
        for i in range(p):
            a[i] += gain[i] * err
        for i in range(p):
            for j in range(p):
                P[i][j] = (P[i][j] - gain[i] * Pphi[j]) / lam
        self._m += 1
        if self._m % self.roots_every == 0:
            self._omega = self._frequencies()
            self._out = _freeze(self._omega, [0.0] * p, [True] * p, [0.0] * p, self._rejected)
        return self._out

    def _frequencies(self) -> list[float]:
        """Frequencies from the palindromic polynomial via the substitution u = z + 1/z."""
        p = self.p
        coef = [1.0, *self._a, *self._a[-2::-1], 1.0]  # degree 2p palindromic
        roots = np.roots(coef)
        # keep upper-half-plane roots, nearest the unit circle first
        ang = np.angle(roots)
        cand = sorted(float(a) for a, r in zip(ang, roots, strict=True) if a > 1e-6
                      and abs(abs(r) - 1.0) < 0.5)
        om = [c * self.fs_d for c in cand]
        out = []
        for j, b in enumerate(self.bands):
            inside = [w for w in om if b.lo <= w <= b.hi]
            if inside:
                w = min(inside, key=lambda v: abs(v - self._omega[j]))
            elif j < len(om):
                w = min(max(om[j], b.lo), b.hi)
            else:
                w = self._omega[j]
            out.append(w)
        return out[:p]


def hann_three_bin_delta(xm1: complex, x0: complex, xp1: complex) -> float:
    """Fractional-bin offset of a tone from three periodic-Hann DFT bins (exact, 1 tone)."""
    den = 2.0 * x0 - xm1 - xp1
    if den == 0:
        return 0.0
    return float(2.0 * ((xm1 - xp1) / den).real)


class IpDFTEstimator:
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
        self.bands = _check(bands, fs)
        self.fs = float(fs)
        self.n_win = int(round(window * fs))
        self.n_hop = max(1, int(round(hop * fs)))
        self.lock_db = float(lock_db)
        self._filt = _Biquads(_hp_sos(self.bands, fs, highpass))
        self._hann = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(self.n_win) / self.n_win)
        bin_w = 2.0 * math.pi * fs / self.n_win
        self.bin_w = bin_w
        self._kranges = [
            (max(1, int(math.floor(b.lo / bin_w))), int(math.ceil(b.hi / bin_w)))
            for b in self.bands
        ]
        self.reset()

    def reset(self) -> None:
        p = len(self.bands)
        self._filt.reset()
        self._buf = np.zeros(self.n_win)
        self._pos = 0
        self._count = 0
        self._rejected = 0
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
