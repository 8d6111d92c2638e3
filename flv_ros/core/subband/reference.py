r"""Actuator-referenced input-output estimate of the sub-band estimator (step 7 of
:mod:`flv_ros.core.estimator`): the command through the same channels, a per-band ARX
fit by exponentially weighted least squares, gated by its
predicted standard deviation.

7. **Input-output (actuator-referenced) estimate** (``reference="arx"``;
   off by default, and then ``delta`` is ignored and steps 1-6 are unchanged bit for
   bit).  Why: in closed loop the oscillation in ``q`` is at the *closed-loop* pole, moved
   by the autopilot's feedback (1-2 % from the plant's omega_j on the default scenario in
   mode none: docs/estimator.md, "Closed loop"), and steps 1-6 measure that pole.  The
   command ``u`` (``delta``) is run through the same high-pass, heterodyne channel,
   decimation and neighbour combination (step 2b, the same ratios) as ``q``; the channel is
   linear and the plant LTI over the window, so the channel outputs obey the plant's
   frequency-shifted dynamics.  Near the band the mode is one complex pole
   ``a = exp((-zeta omega + j(omega_d - omega_c)) T)`` (``T = D/fs``) and the rest of the
   plant (servo, delay, rigid body, the other modes' skirts) a short FIR, so per band::

       z[m] = a z[m-1] + sum_{k=1}^{n_b} b_k u_b[m - d - k + 1] + e[m]
       phi[m] = [z[m-1], u_b[m-d], ..., u_b[m-d-n_b+1]]^T,   theta = [a, b_1..b_n_b]^T

   fitted by exponentially weighted least squares (RLS with forgetting
   ``lambda = exp(-T/reference_memory)``, solved exactly from the normal equations)::

       R[m] = lambda R[m-1] + conj(zeta[m]) phi[m]^T,   r[m] = lambda r[m-1] + conj(zeta[m]) z[m]
       theta = R^{-1} r,        omega_ref = clip(omega_c + arg(a) / T, lo, hi)

   with ``zeta = phi`` (equation error); defaults ``n_b = 3``,
   ``d = 1``, memory 2 s.  The fit starts after the channel's start-up products, restarts
   on a gap, and is considered once it holds one memory time constant of data.  Its
   predicted standard deviation (LS covariance ``sigma_e^2 R^-1``, the equation error
   taken white)::

       sigma_e^2 = (S_zz - Re(r^H theta)) / (W - n_par),   S_zz = sum lambda^k |z|^2,
       W = sum lambda^k,     sigma_omega = sqrt(sigma_e^2 [R^-1]_00) / (|a| T)

   gates it: ``omega_ref`` is the output while the band is locked (lock detector of step
   4, unchanged) and ``sigma_omega <= reference_max_sigma * omega_c`` (1 %); otherwise
   the output-only estimate of steps 1-6 is output (the last used ``omega_ref`` is held
   after a loss of lock).  The prediction follows the actual error within a small factor
   (the equation error is not white: the channel colours it).

   Identifiability (docs/estimator.md): the fit separates ``a`` from the loop only
   through the part of ``u_b`` that is *not* a filtered copy of ``z``.  With the
   autopilot a static gain on the measured rate and angle and no in-band external input,
   that part is tens of dB below ``u_b``'s power (only the INS angle noise through
   ``k_theta``): the fit is then ill-conditioned, the gate rejects it and the output is
   the output-only one.  With an in-band excitation of the command (a dither), or on
   open-loop input-output data, the fit beats the output-only estimate (a mode driven by
   a broadband input has broadband response in its band, which biases an output-only
   one-tone predictor).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from flv_ros.core.subband.bank import cascade, highpass_step
from flv_ros.core.subband.config import EstimatorConfig
from flv_ros.core.subband.linalg import solve

__all__ = ["InputOutputMixin"]


class InputOutputMixin:
    """Input-output fit of :class:`~flv_ros.core.subband.estimator.SubbandEstimator` (step 7)."""

    def _init_reference(self, cfg: EstimatorConfig, settles: Sequence[int]) -> None:
        """Store the constants of the input-output fit (validated by the config)."""
        reference, reference_memory = cfg.reference, cfg.reference_memory
        reference_inputs, reference_delay = cfg.reference_inputs, cfg.reference_delay
        self.reference = reference
        self.reference_inputs = int(reference_inputs)
        self.reference_delay = int(reference_delay)
        self.reference_memory = float(reference_memory)
        self._ref_lambda = math.exp(-self.decimation / (self.fs * self.reference_memory))
        # warm-up: the fit is used once its weight sum exceeds one time constant's worth
        self._ref_min_n = max(4 * (self.reference_inputs + 1),
                              int(round(self.reference_memory * self.fs / self.decimation)))
        self._ref_skip0 = tuple(settles)  # channel start-up products left out
        self.reference_max_sigma = float(cfg.reference_max_sigma)
        self._ref_max_sigma = tuple(self.reference_max_sigma * c for c in self.centres)

    def _reset_reference(self) -> None:
        """Initial state of the input-output fit (empty sums, nominal estimates)."""
        nb = self.n_modes
        npar = self.reference_inputs + 1
        self._ru_hs1 = 0.0
        self._ru_hs2 = 0.0
        self._ru_state = [[0j, 0j] * len(self._sos[j]) for j in range(nb)]
        self._ru_y = [0j] * nb
        self._ru_hist = [[0j] * (self.reference_delay + npar) for _ in range(nb)]
        self._rz_prev = [0j] * nb
        self._ref_r = [[0j] * (npar * npar) for _ in range(nb)]
        self._ref_v = [[0j] * npar for _ in range(nb)]
        self._ref_n = [0] * nb
        self._ref_zz = [0.0] * nb
        self._ref_w = [0.0] * nb
        self._ref_sigma = [math.inf] * nb
        self._ref_skip = list(self._ref_skip0)
        self._ref_omega = [bd.nominal for bd in self.bands]
        self._ref_ok = [False] * nb
        self._ref_last = [b.nominal for b in self.bands]
        self._ref_used = [False] * nb
        self._ref_gap = False

    def _ref_restart(self, j: int) -> None:
        """Empty the fit of band ``j`` (a gap or a sample without ``delta``)."""
        npar = self.reference_inputs + 1
        self._ref_r[j] = [0j] * (npar * npar)
        self._ref_v[j] = [0j] * npar
        self._ref_n[j] = 0
        self._ref_zz[j] = 0.0
        self._ref_w[j] = 0.0
        self._ref_sigma[j] = math.inf
        self._ref_ok[j] = False

    def _reference_filter(self, dv: float) -> None:
        """High-pass and channel filters of step 1-2 applied to ``delta`` (step 7)."""
        hp = self._hp
        if hp is not None:
            dv, self._ru_hs1, self._ru_hs2 = highpass_step(hp, dv, self._ru_hs1, self._ru_hs2)
        tw = self._twiddle
        idx = self._idx
        for j in range(self.n_modes):
            self._ru_y[j] = cascade(self._sos[j], self._ru_state[j], dv * tw[idx[j]])

    def _reference_step(self, zs: list[complex], gap: bool) -> None:
        """Input-output fit of every band at a decimation instant (step 7)."""
        nb = self.n_modes
        gap = gap or self._ref_gap
        self._ref_gap = False
        us = self._combine(self._ru_y) if self.cancel else list(self._ru_y)  # step 2b
        lam = self._ref_lambda
        nbi = self.reference_inputs
        npar = nbi + 1
        d = self.reference_delay
        t_dec = self.decimation / self.fs
        for j in range(nb):
            hist = self._ru_hist[j]
            hist.pop()
            hist.insert(0, us[j])  # hist[k] = u[m - k]
            z = zs[j]
            zp = self._rz_prev[j]
            self._rz_prev[j] = z
            if gap:
                self._ref_restart(j)
                self._ref_skip[j] = self._ref_skip0[j] + d + npar
                continue
            if self._ref_skip[j] > 0:
                self._ref_skip[j] -= 1
                continue
            phi = [zp] + hist[d:d + nbi]
            rm = self._ref_r[j]
            rv = self._ref_v[j]
            for r in range(npar):
                ic = phi[r].conjugate()
                row = r * npar
                for c in range(npar):
                    rm[row + c] = lam * rm[row + c] + ic * phi[c]
                rv[r] = lam * rv[r] + ic * z
            self._ref_zz[j] = lam * self._ref_zz[j] + (z.real * z.real + z.imag * z.imag)
            self._ref_w[j] = lam * self._ref_w[j] + 1.0
            self._ref_n[j] += 1
            if self._ref_n[j] < self._ref_min_n:
                continue
            theta = solve(rm, rv, npar)
            e0 = [1.0 + 0j] + [0j] * nbi
            col = None if theta is None else solve(rm, e0, npar)
            if theta is None or col is None:
                self._ref_ok[j] = False
                self._ref_sigma[j] = math.inf
                continue
            a = theta[0]
            band = self.bands[j]
            om = self.centres[j] + math.atan2(a.imag, a.real) / t_dec
            self._ref_omega[j] = band.lo if om < band.lo else band.hi if om > band.hi else om
            # standard deviation of omega_ref from the LS covariance sigma_e^2 R^-1
            # (ARX: e white assumed; the channel colours e, so this is a figure of merit)
            res = self._ref_zz[j] - sum((rv[k].conjugate() * theta[k]).real
                                        for k in range(npar))
            dof = self._ref_w[j] - npar
            var_a = (max(res, 0.0) / dof) * abs(col[0].real) if dof > 0 else math.inf
            aa = abs(a)
            self._ref_sigma[j] = (math.sqrt(var_a) / (aa * t_dec) if aa > 0 and
                                  math.isfinite(var_a) else math.inf)
            self._ref_ok[j] = self._ref_sigma[j] <= self._ref_max_sigma[j]
        self._out = None

    @property
    def reference_sigma(self) -> np.ndarray:
        """Predicted standard deviation of :attr:`reference_omega`, rad/s (inf: no fit)."""
        return np.array(self._ref_sigma, dtype=float)

    @property
    def reference_omega(self) -> np.ndarray:
        """The input-output (step 7) estimates, rad/s (nominal until a fit exists)."""
        return np.array(self._ref_omega, dtype=float)

    def _with_reference(self, omega: list[float]) -> list[float]:
        """The output estimates with ``omega_ref`` where it passes the gate while locked (the
        last used one held after a loss of lock)."""
        omega = list(omega)
        for j in range(self.n_modes):
            if self._lock[j] and self._ref_ok[j]:
                omega[j] = self._ref_last[j] = self._ref_omega[j]
                self._ref_used[j] = True
            elif self._ref_used[j] and not self._lock[j]:
                omega[j] = self._ref_last[j]
        return omega
