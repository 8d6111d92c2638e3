r"""Sliding-window subspace estimator: forward-backward ESPRIT on the full band.

The high-passed, low-passed (1.3 max hi) rate is decimated by ``D`` and every ``hop`` s
the last ``window`` s, x[0..N-1], are analysed.  A sum of r damped complex exponentials
x[n] = sum_i c_i lambda_i^n spans, in the m-row Hankel matrix H_{k,l} = x[k + l], the
r-dimensional column space of the Vandermonde V_{k,i} = lambda_i^k, which has the shift
invariance V[1:] = V[:-1] diag(lambda).  ESPRIT::

    R   = H H^* / K,   R_fb = (R + J conj(R) J) / 2          (forward-backward, J exchange)
    U_s = the r dominant eigenvectors of R_fb (r = 2 per real mode)
    Psi = pinv(U_s[:-1]) U_s[1:],   lambda_i = eig(Psi),   omega_i = arg(lambda_i) f_s / D

(:func:`esprit_poles` without the forward-backward average is exact for a noiseless sum
of damped exponentials; the average assumes |lambda| = 1 and is used with noise.)  Per
band: the candidate with arg(lambda) in the band and the largest least-squares amplitude
|c_i| (a fit of the undamped exponentials to the window); the band SNR is
(2|c_i|)^2/2 over the noise power, the mean of the m - r smallest eigenvalues of R_fb.
Lock: SNR >= ``lock_db``; unlocked, the estimate holds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import signal

from flv_ros.core.estimator import Band, EstimatorOutput
from flv_ros.core.reference_estimators.common import (
    Biquads,
    StreamingOutput,
    check_bands,
    highpass_sos,
)

__all__ = ["ESPRITEstimator", "esprit_poles"]


def esprit_poles(x: np.ndarray, r: int, m: int, *,
                 forward_backward: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(the r poles lambda_i, the eigenvalues of R, descending) of the window ``x``."""
    x = np.asarray(x)
    K = x.size - m + 1
    if K < 1 or r >= m:
        raise ValueError("need len(x) >= m and r < m")
    H = np.lib.stride_tricks.sliding_window_view(x, K)[:m]  # (m, K), H[k, l] = x[k + l]
    R = H @ H.conj().T / K
    if forward_backward:
        R = 0.5 * (R + np.flip(R.conj()))
    ev, vec = np.linalg.eigh(R)
    order = np.argsort(ev)[::-1]
    Us = vec[:, order[:r]]
    Psi = np.linalg.pinv(Us[:-1]) @ Us[1:]
    return np.linalg.eigvals(Psi), ev[order]


class ESPRITEstimator(StreamingOutput):
    """Sliding-window ESPRIT estimator (module docstring).

    Parameters
    ----------
    bands : sequence of Band
    fs : float
        Sample rate, Hz.
    window, hop : float
        Analysis window and hop, s.
    rows : int
        Rows m of the Hankel matrix.
    lock_db : float
        Band SNR for lock, dB.
    """

    def __init__(self, bands: Sequence[Band], fs: float = 500.0, *, window: float = 2.0,
                 hop: float = 0.1, rows: int = 40, lock_db: float = 3.0,
                 decimation: int | None = None, highpass: float | None = None) -> None:
        self.bands = check_bands(bands, fs)
        self.fs = float(fs)
        top = max(b.hi for b in self.bands)
        if decimation is None:
            decimation = max(1, int(2.0 * math.pi * fs // (4.0 * top)))
        self.decimation = int(decimation)
        self.fs_d = self.fs / self.decimation
        self.n_win = int(round(window * self.fs_d))
        self.n_hop = max(1, int(round(hop * self.fs_d)))
        self.rows = int(rows)
        self.r = 2 * len(self.bands)
        self.lock_db = float(lock_db)
        sos_hp = highpass_sos(self.bands, fs, highpass)
        sos_lp = signal.butter(4, min(1.3 * top / (math.pi * fs), 0.95), output="sos")
        self._filt = Biquads(sos_lp if sos_hp is None else np.vstack([sos_hp, sos_lp]))
        self.reset()

    def reset(self) -> None:
        self._buf: list[float] = []
        self._reset_stream()

    def update(self, q: float, delta: float | None = None) -> EstimatorOutput:
        """Process one sample (non-finite samples are rejected)."""
        y = self._decimated(q)
        if y is None:
            return self._out
        self._buf.append(y)
        if len(self._buf) > self.n_win:
            del self._buf[0]
        self._m += 1
        if len(self._buf) == self.n_win and self._m % self.n_hop == 0:
            self._analyse(np.array(self._buf))
            self._publish()
        return self._out

    def _analyse(self, x: np.ndarray) -> None:
        lam, ev = esprit_poles(x, self.r, self.rows, forward_backward=True)
        noise = max(float(np.mean(ev[self.r:])), 1e-12 * float(ev[0]), 1e-300)
        w = np.angle(lam) * self.fs_d
        z = np.exp(1j * np.angle(lam))  # undamped exponentials for the amplitude fit
        V = z[None, :] ** np.arange(x.size)[:, None]
        c = np.linalg.lstsq(V, x.astype(complex), rcond=None)[0]
        for j, b in enumerate(self.bands):
            inside = np.flatnonzero((w >= b.lo) & (w <= b.hi))
            if inside.size == 0:
                self._lock[j], self._snr[j] = False, 0.0
                continue
            k = inside[int(np.argmax(np.abs(c[inside])))]
            amp = 2.0 * abs(c[k])
            self._amp[j] = amp
            self._snr[j] = 10.0 * math.log10(amp * amp / 2.0 / noise + 1e-300)
            self._lock[j] = self._snr[j] >= self.lock_db
            if self._lock[j]:
                self._omega[j] = float(w[k])
