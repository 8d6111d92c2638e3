r"""Per-band one-pole predictor with variable window levels (steps 3 and 3b of
:mod:`flv_ros.core.estimator`), and the optional transient annihilator ahead of it.

3. **Per-band adaptive estimator: one-pole complex linear predictor at lag ``L_b``.**
   In band ``b`` the dominant mode is ``z_b[m] ~ (A/2)|H| e^{j(Delta m D/fs + phi)}``
   with ``Delta = omega - omega_c,b``.  The one-pole predictor
   ``z_b[m] = a_b z_b[m - L_b]``, fitted by least squares over a sliding window of
   ``M`` decimated samples (the RLS solution with a rectangular window), is::

       a_b = R_b / P_b,  R_b[m] = sum_{i=m-M+1}^{m} z_b[i] conj(z_b[i - L_b])
                         P_b[m] = sum_i |z_b[i - L_b]|^2

   and the frequency follows from the pole angle::

       omega_hat_b = clip(omega_c,b + arg(R_b) / tau_b, lo_b, hi_b),  tau_b = L_b D / fs

   The lag ``L_b`` is chosen at construction, subject to ``W_b tau_b <= 2.2 rad`` (no
   phase wrap inside the band), as the one where the normalised autocorrelation of the
   channel's noise, ``rho_n(k) = sum h_b[i] h_b[i+k] / sum h_b[i]^2``, is smallest:
   white noise then adds (almost) nothing to ``R_b`` and the estimate is unbiased
   (an ordinary lag-1 predictor is biased toward the band centre by ~``rho_n/SNR``).
   The sums are kept in ring buffers (add newest, subtract oldest) and re-summed from
   the buffer each time it wraps, so round-off is bounded.


3b. **Variable (two-timescale) window: long-lag levels with a change detector.**  The
   short window above (``M`` = 0.5 s, lag ``tau`` ~ 0.1-0.24 s) is fast but far from the
   Cramer-Rao bound of a long stationary record.  Per band, levels ``l`` = 1, 2 with lags
   ``K_l`` (``long_lags`` = 0.5, 1.5 s) keep *growing* sums over the products since the
   last change, ``m_l`` = 1 .. ``M_l`` (``long_windows`` = 1.5, 4 s), then sliding::

       R_l = sum_{i = n - m_l + 1}^{n} z[i] conj(z[i - K_l]),   (both samples after the change)
       omega_l = omega_c + (arg R_l + 2 pi k_l) / tau_l,         tau_l = K_l D / fs

   ``k_l`` (phase unwrapping) is the integer that puts ``omega_l`` nearest the best lower
   level's estimate; a level is only used when that reference's standard deviation times
   ``tau_l`` is <= 0.25 rad (no wrong wrap).  With the channel noise's normalised
   autocorrelation ``r(k)`` at decimated lags and band SNR ``s``, the phase error of
   ``R_l`` is ``(1/m) sum_i (dphi_i - dphi_{i-K})`` (+ a noise x noise term), so::

       var(omega_l) = [lin(m, K)/s + nn(m, K)/s^2] / tau_l^2
       lin(m, K) = (1/(2 m^2)) sum_k r(k) [2 T_m(k) - T_m(k - K) - T_m(k + K)]
       nn(m, K)  = (1/(2 m^2)) sum_k T_m(k) r(k)^2,         T_m(k) = max(0, m - |k|)

   (for white decimated noise: ``lin = 1/m`` for ``m <= K``, ``K/m^2`` beyond; with
   ``K`` ~ 1.5 s and ``m`` ~ 4 s this is within ~10 % of the CRB ``12/(s S^3)`` of a span
   ``S = m + K``, against ~``1/(m tau^2)`` for the short window).  The tables are computed
   at construction; the output is the minimum-variance level (short window included).
   ``s`` = max(lock-window SNR, short-window SNR - 6 dB): the lock-window coherence drops
   under a frequency drift, which would inflate the predicted variance and blind the
   detector below.

   Change detector: once the short window holds only post-change data
   (``n_since > L + M``), a change (step, onset, or a drift the long window can no longer
   follow) is declared when::

       (omega_short - omega_level)^2 > change_sigma^2 (var_short + var_level) + (2e-3 omega_c)^2

   (``change_sigma`` = 4.5: with the neighbours cancelled the band SNR is higher and the
   variance model tighter, and a 4-sigma bound gives false changes at 6-10 dB band SNR);
   all long levels then
   restart and the output falls back to the short window, which re-settles a step in
   < 1 s.  Under a linear drift ``wdot`` the long level lags the short one by
   ``wdot (delay_l - delay_short)``; the detector restarts it
   as soon as that exceeds the bound, so drift tracking stays at the short window's
   accuracy while a stationary mode gets the 4 s estimate.  Lock acquisition is a change
   too.  A rejected sample at a decimation instant leaves a gap in the decimated sequence:
   the levels restart and the output is held for the channel settling time plus the short
   window (the held long estimate is better than any from the corrupted channel output).

Transient annihilator (step 2b): with ``annihilate`` = 1 (2) FIR zeros on the slowest
(two slowest) decimated pole pair(s) of ``h_b`` (``lambda = p^D``),
``w[m] = z[m] + sum_i a_i z[m - i]`` with ``1 + sum_i a_i q^-i = prod (1 - lambda q^-1)``,
feed the predictor; off by default: it
removes the channel's onset transient but its SNR loss and image/leakage gain delay the
lock.  The noise autocorrelation the lag choice and the variance model use is then that of
the annihilated channel, and its noise gain enters the band SNR (``kappa``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import signal

__all__ = [
    "CHANGE_FLOOR", "EST_MARGIN_DB", "PredictorMixin", "annihilated_autocorrelation",
    "annihilator", "best_lag", "lag_variance", "level_specs", "level_variance",
    "noise_autocorrelation",
]

CHANGE_FLOOR = 2e-3
"""Relative floor of the change detector's bound: with the neighbours cancelled the band
SNR reaches ~40 dB, and residual (non-noise) short-window errors of ~0.1 % must not
count as a change."""

EST_MARGIN_DB = 6.0
"""The short-window band SNR, less this margin, may raise the SNR used by the variance
model above the lock-window SNR (which a frequency drift lowers), dB."""


def noise_autocorrelation(h: np.ndarray, energy: float, d: int, kmax: int) -> np.ndarray:
    """``rho_n(k D) = sum h[i] h[i + k D] / sum h[i]^2`` for ``k = 0 .. kmax`` (decimated lags)."""
    return np.array([1.0] + [float(np.dot(h[:-k * d], h[k * d:]) / energy)
                             for k in range(1, kmax + 1)])


def annihilator(sos: np.ndarray, d: int, n_pairs: int) -> np.ndarray:
    """FIR ``[1, a_1, ...]`` with zeros on the ``n_pairs`` slowest decimated pole pairs of
    ``sos`` (``[1.0]``: no annihilator)."""
    lam = np.asarray(signal.sos2zpk(sos)[1], dtype=complex) ** d
    lam = lam[np.argsort(-np.abs(lam), kind="stable")]
    a_w = np.array([1.0])
    for pr in range(n_pairs):
        pair = lam[2 * pr:2 * pr + 2]
        a_w = np.convolve(a_w, np.real(np.poly(pair)))
    return a_w


def annihilated_autocorrelation(r_dec: np.ndarray, a_w: np.ndarray,
                                kmax: int) -> tuple[np.ndarray, float]:
    """Normalised autocorrelation of the channel noise after the FIR ``a_w`` at decimated
    lags, and its noise gain (``r_dec`` itself and 1 for ``a_w = [1]``)."""
    na = a_w.size
    r_full = np.concatenate([r_dec[:0:-1], r_dec])
    rw = np.convolve(np.convolve(r_full, a_w), a_w[::-1])
    rw = rw[kmax + na - 1:]
    noise_gain = float(rw[0])
    return rw[:kmax + 1 - na] / noise_gain, noise_gain


def best_lag(r_w: np.ndarray, max_lag: int) -> tuple[int, float]:
    """Lag ``L_b <= max_lag`` of smallest ``|rho_n(L)|`` (first on ties), and ``rho_n(L_b)``."""
    best, best_r = 1, None
    for lag in range(1, min(max_lag, r_w.size - 1) + 1):
        r = float(r_w[lag])
        if best_r is None or abs(r) < abs(best_r) - 1e-12:
            best, best_r = lag, r
    return best, float(best_r)


def lag_variance(r_dec: np.ndarray, lag: int, m_max: int) -> tuple[list[float], list[float]]:
    """Variance coefficients of ``arg sum_{i<m} z[i] conj(z[i-lag])`` for m = 1..m_max.

    ``r_dec`` is the normalised autocorrelation of the channel noise at decimated lags.
    Returns ``lin[m-1]``, ``nn[m-1]`` with ``var(arg) = lin/snr + nn/snr^2`` (module
    docstring, step 3b).
    """
    kc = r_dec.size - 1
    ks = np.arange(-kc, kc + 1)
    r = r_dec[np.abs(ks)]
    lin, nn = [], []
    for m in range(1, m_max + 1):
        def tri(shift: int, m: int = m) -> np.ndarray:
            return np.maximum(0.0, m - np.abs(ks - shift))
        cw = 2.0 * tri(0) - tri(lag) - tri(-lag)
        lin.append(float(max(np.dot(r, cw), 1e-12) / (2.0 * m * m)))
        nn.append(float(np.dot(r * r, tri(0)) / (2.0 * m * m)))
    return lin, nn


def level_specs(lag0: int, long_lags: Sequence[float], long_windows: Sequence[float],
                fs_d: float) -> tuple[tuple[int, int], ...]:
    """``(K_l, M_l)`` of the long levels in decimated samples, lags strictly increasing
    from the short window's ``lag0``."""
    specs = []
    prev = lag0
    for lag_s, win_s in zip(long_lags, long_windows, strict=True):
        k_l = max(prev + 1, int(round(lag_s * fs_d)))
        specs.append((k_l, max(2, int(round(win_s * fs_d)))))
        prev = k_l
    return tuple(specs)


def level_variance(r_dec: np.ndarray, specs: Sequence[tuple[int, int]], d: int,
                   fs: float) -> list[tuple[list[float], list[float], float]]:
    """Per level: ``lin``, ``nn`` for m = 1..M_l and ``1/tau_l^2`` (step 3b)."""
    tabs = []
    for k_l, m_max in specs:
        lin, nn = lag_variance(r_dec, k_l, m_max)
        tau_l = k_l * d / fs
        tabs.append((lin, nn, 1.0 / tau_l**2))
    return tabs


class PredictorMixin:
    """Per-band predictor sums and long levels of
    :class:`~flv_ros.core.subband.estimator.SubbandEstimator` (steps 3, 3b)."""

    def _window_sums(self, j: int, z: complex) -> tuple[complex, float, complex, float]:
        """Push ``z_b[m]`` (annihilated) into band ``j``'s ring sums: ``R, P`` of the
        estimation window and of the lock window, ``(r_est, p_est, r_lock, p_lock)``."""
        # transient annihilator (module docstring)
        past = self._zpast[j]
        w = z
        if past:
            coef = self.annihilator[j]
            for i in range(len(past)):
                w += coef[i] * past[i]
            past.pop()
            past.insert(0, z)
        zr = self._zring[j]
        zp = self._zpos[j]
        zl = zr[zp]
        zr[zp] = w
        zp += 1
        self._zpos[j] = 0 if zp >= len(zr) else zp
        prod = w * zl.conjugate()
        pw = abs(prod)
        if self._startup[j] > 0:
            # the channel filters start from rest: their start-up transient is not a tone
            self._startup[j] -= 1
            prod = 0j
            pw = 0.0
        pring = self._pring[j]
        wring = self._wring[j]
        n_lock = self.n_lock[j]
        n_win = self.n_window
        k = self._ppos[j]
        ke = k - n_win
        if ke < 0:
            ke += n_lock
        r_est = self._r_est[j] + prod - pring[ke]
        p_est = self._p_est[j] + pw - wring[ke]
        r_lock = self._r_lock[j] + prod - pring[k]
        p_lock = self._p_lock[j] + pw - wring[k]
        pring[k] = prod
        wring[k] = pw
        k += 1
        if k >= n_lock:  # ring wrapped: re-sum exactly so round-off cannot accumulate
            k = 0
            r_lock = sum(pring, 0j)
            p_lock = math.fsum(wring)
            r_est = sum(pring[n_lock - n_win:], 0j)
            p_est = math.fsum(wring[n_lock - n_win:])
        self._ppos[j] = k
        self._r_est[j] = r_est
        self._p_est[j] = p_est
        self._r_lock[j] = r_lock
        self._p_lock[j] = p_lock
        return r_est, p_est, r_lock, p_lock

    def _restart_levels(self, j: int) -> None:
        """Restart the long levels of band ``j`` (a change, an acquisition or a gap)."""
        self._nsince[j] = 0
        cnt, sums, pos = self._lcnt[j], self._lsum[j], self._lpos[j]
        for lv in range(len(cnt)):
            cnt[lv] = 0
            sums[lv] = 0j
            pos[lv] = 0

    def _long_levels(self, j: int, z: complex, om0: float, snr_db: float) -> tuple[float, int]:
        """Advance the long-lag sums of band ``j``; the minimum-variance estimate.

        ``om0`` is the short-window estimate.  Returns ``(omega, level)``, level -1 for
        the short window.  A change (``|om0 - omega| > change_sigma * sigma``) restarts
        the long levels (module docstring, step 3b).
        """
        hist = self._hist[j]
        n_hist = len(hist)
        hp = self._hpos[j]
        hist[hp] = z
        ns = self._nsince[j] + 1
        self._nsince[j] = ns
        specs = self.levels[j]
        cnt, sums, pos, rings = self._lcnt[j], self._lsum[j], self._lpos[j], self._lring[j]
        for lv in range(len(specs)):
            k_l, m_max = specs[lv]
            if ns <= k_l:
                break  # longer lags are not post-change either
            i = hp - k_l
            zl = hist[i + n_hist if i < 0 else i]
            prod = z * zl.conjugate()
            ring = rings[lv]
            p = pos[lv]
            c = cnt[lv]
            if c < m_max:
                sm = sums[lv] + prod
                cnt[lv] = c + 1
            else:
                sm = sums[lv] + prod - ring[p]
            ring[p] = prod
            p += 1
            if p >= m_max:  # wrapped (ring full): re-sum, bounded round-off
                p = 0
                sm = sum(ring, 0j)
            sums[lv] = sm
            pos[lv] = p
        hp += 1
        self._hpos[j] = 0 if hp >= n_hist else hp
        if not self._lock[j]:
            return om0, -1
        if ns <= self._hold[j]:
            return self._omega[j], self._level[j]
        snr = 10.0 ** (0.1 * snr_db)
        if snr < 1e-3:
            snr = 1e-3
        lin0, nn0, it0 = self._var0[j]
        v0 = (lin0 / snr + nn0 / (snr * snr)) * it0
        best, v_best, level = om0, v0, -1
        centre = self.centres[j]
        tabs = self._lvl_var[j]
        two_pi = 2.0 * math.pi
        for lv in range(len(specs)):
            c = cnt[lv]
            if c == 0:
                break
            lin, nn, it = tabs[lv]
            v = (lin[c - 1] / snr + nn[c - 1] / (snr * snr)) * it
            if v >= v_best or v_best > 0.0625 * it:  # not better, or ambiguous phase
                continue
            sm = sums[lv]
            a = math.atan2(sm.imag, sm.real)
            tau_l = specs[lv][0] * self.decimation / self.fs
            n_wrap = round(((best - centre) * tau_l - a) / two_pi)
            best, v_best, level = centre + (a + two_pi * n_wrap) / tau_l, v, lv
        if level >= 0 and ns > self.lags[j] + self.n_window:
            d = om0 - best
            tol = self.change_sigma**2 * (v0 + v_best) + (CHANGE_FLOOR * centre) ** 2
            if d * d > tol:  # the short window disagrees: a change, restart
                self._restart_levels(j)
                self.changes[j] += 1
                return om0, -1
        return best, level
