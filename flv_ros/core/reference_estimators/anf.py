r"""Adaptive-notch-filter cascade (Nehorai's constrained notch, an equivalent of
Regalia's lattice ANF): one second-order notch per band, in series.

Stage j, with input x (the output of stage j - 1, the high-passed rate for stage 1), notch
parameter a = -2 cos(omega dt) and pole radius rho_j (zeros on the unit circle, poles at
radius rho on the same angle, so the notch width is about 2 (1 - rho) rad/sample)::

    e[n]   = x[n] + a x[n-1] + x[n-2] - rho a e[n-1] - rho^2 e[n-2]       (notch output)
    psi[n] = x[n-1] - rho e[n-1] - rho a psi[n-1] - rho^2 psi[n-2]         (d e / d a)
    R[n]   = lambda R[n-1] + (1 - lambda) psi[n]^2
    a     <- a - mu e[n] psi[n] / R[n]          (normalised gradient; a held inside band j)
    omega_hat = arccos(-a / 2) / dt

psi is the input through a resonator at the notch, so each stage adapts on its own band.
1 - rho_j = ``width`` nominal_j dt (the notch's half-width a fraction ``width`` of the
band's nominal frequency).  Lock: the power the notch removes over the input power in
its width, P_x - P_e against P_e 2 (1 - rho) / pi, as a band SNR in dB (>= ``lock_db``);
unlocked, the estimate holds its last locked value (the notch keeps adapting).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from flv_ros.core.estimator import Band, EstimatorOutput
from flv_ros.core.reference_estimators.common import (
    Biquads,
    StreamingOutput,
    check_bands,
    highpass_sos,
)

__all__ = ["ANFCascadeEstimator"]


class ANFCascadeEstimator(StreamingOutput):
    """Cascade of band-bounded adaptive notches (module docstring).

    Parameters
    ----------
    bands : sequence of Band
    fs : float
        Sample rate, Hz.
    mu : float
        Normalised gradient step.
    width : float
        Notch half-width as a fraction of each band's nominal frequency.
    memory : float
        Time constant of the power averages (R, lock), s.
    lock_db : float
        Band SNR for lock, dB.
    """

    def __init__(self, bands: Sequence[Band], fs: float = 500.0, *, mu: float = 0.004,
                 width: float = 0.08, memory: float = 0.5, lock_db: float = 6.0,
                 highpass: float | None = None) -> None:
        self.bands = check_bands(bands, fs)
        self.fs = float(fs)
        self.dt = 1.0 / self.fs
        self.mu = float(mu)
        self.rho = [1.0 - width * b.nominal * self.dt for b in self.bands]
        self.lam = math.exp(-1.0 / (memory * self.fs))
        self.lock_db = float(lock_db)
        self._a_lim = [(-2.0 * math.cos(b.lo * self.dt), -2.0 * math.cos(b.hi * self.dt))
                       for b in self.bands]
        self._filt = Biquads(highpass_sos(self.bands, fs, highpass))
        self.reset()

    def reset(self) -> None:
        p = len(self.bands)
        self._filt.reset()
        self._a = [-2.0 * math.cos(b.nominal * self.dt) for b in self.bands]
        self._st = [[0.0] * 6 for _ in range(p)]  # x1, x2, e1, e2, psi1, psi2
        self._R = [1e-12] * p
        self._px = [0.0] * p
        self._pe = [0.0] * p
        self._n = 0
        self._reset_output()

    def update(self, q: float, delta: float | None = None) -> EstimatorOutput:
        """Process one sample (non-finite samples are rejected)."""
        x = float(q)
        p = len(self.bands)
        if not math.isfinite(x):
            return self._reject()
        x = self._filt(x)
        lam = self.lam
        for j in range(p):
            a, rho = self._a[j], self.rho[j]
            x1, x2, e1, e2, s1, s2 = self._st[j]
            e = x + a * x1 + x2 - rho * a * e1 - rho * rho * e2
            psi = x1 - rho * e1 - rho * a * s1 - rho * rho * s2
            self._R[j] = lam * self._R[j] + (1.0 - lam) * psi * psi
            a -= self.mu * e * psi / (self._R[j] + 1e-300)
            lo, hi = self._a_lim[j]
            a = min(max(a, lo), hi)
            self._a[j] = a
            self._st[j] = [x, x1, e, e1, psi, s1]
            self._px[j] = lam * self._px[j] + (1.0 - lam) * x * x
            self._pe[j] = lam * self._pe[j] + (1.0 - lam) * e * e
            x = e  # the next stage sees this notch's output
        self._n += 1
        if self._n % 10 == 0:
            for j in range(p):
                removed = max(self._px[j] - self._pe[j], 0.0)
                ref = self._pe[j] * 2.0 * (1.0 - self.rho[j]) / math.pi + 1e-300
                self._snr[j] = 10.0 * math.log10(removed / ref + 1e-300)
                self._lock[j] = self._snr[j] >= self.lock_db
                if self._lock[j]:
                    self._omega[j] = math.acos(max(-1.0, min(1.0, -self._a[j] / 2.0))) * self.fs
            self._publish()
        return self._out
