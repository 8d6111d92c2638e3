r"""The sub-band estimator's steps 1-4 over a leading batch axis (B runs, P planes).

:class:`BatchEstimator` runs, per run and channel, what
:class:`~flv_ros.core.subband.estimator.SubbandEstimator` runs with the options of
:func:`short_window_config` (steps of :mod:`flv_ros.core.estimator`): the high-pass, the
heterodyne DFT channel and its Butterworth low-pass, decimation, the lag-L predictor over
the sliding window (sums updated incrementally and re-summed when the ring wraps, as the
scalar), the band SNR, lock with hysteresis and fill penalty, the out-of-band coarse check
and the hold on loss.  Its tables are the scalar's own
(:func:`~flv_ros.core.subband.design.design_channels`).  Not batched (off in the short-
window estimator): the long-lag refinement (step 3b: one long level whose lag exceeds the
run, so its sums never fill), neighbour cancellation, annihilator, fast path, amplitude.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from flv_ros.core.estimator import Band, SubbandEstimator
from flv_ros.core.subband.config import EstimatorConfig
from flv_ros.core.subband.design import check_bands, design_channels
from flv_ros.core.subband.lock import SNR_CEIL_DB, SNR_FLOOR_DB


def short_window_config(duration_s: float) -> EstimatorConfig:
    """The options the batch reproduces for a run of ``duration_s`` (module docstring)."""
    return EstimatorConfig(long_lags=(float(duration_s) + 1.0,), long_windows=(1.0,),
                           cancel=False, annihilate=0, fast=False)


def short_window_estimator(bands: Sequence[Band], fs: float, duration_s: float
                           ) -> SubbandEstimator:
    """The scalar estimator the batch reproduces (:func:`short_window_config`)."""
    return SubbandEstimator(bands, fs, short_window_config(duration_s))


class BatchEstimator:
    """Steps 1-4 of :class:`SubbandEstimator` over (B, planes) inputs (module docstring)."""

    def __init__(self, bands: Sequence[Sequence[Band]], fs: float, batch: int,
                 duration_s: float):
        cfg = short_window_config(duration_s)
        band_sets = [check_bands(b, fs)[0] for b in bands]
        fs = float(fs)
        chs = [design_channels(b, fs, cfg) for b in band_sets]
        c0 = chs[0]
        for ch in chs:
            if (ch.n_dft, ch.decimation, ch.n_window) != (c0.n_dft, c0.decimation, c0.n_window):
                raise ValueError("planes need the same DFT size, decimation and window")
        self.n_dft, self.D, self.n_win = c0.n_dft, c0.decimation, c0.n_window
        P = len(bands)
        nb = len(band_sets[0])
        self.P, self.nb = P, nb
        C = P * nb
        self.plane_of = np.repeat(np.arange(P), nb)
        chan = [(ch, bs, j) for ch, bs in zip(chs, band_sets, strict=True) for j in range(nb)]
        self.bins = np.array([ch.bins[j] for ch, _, j in chan])
        self.centres = np.array([ch.centres[j] for ch, _, j in chan])
        self.tau = np.array([ch.lags[j] * ch.decimation / fs for ch, _, j in chan])
        self.rho = np.abs(np.array([ch.rho_n[j] for ch, _, j in chan]))
        self.lags = np.array([ch.lags[j] for ch, _, j in chan]).astype(int)
        self.n_lock = np.array([ch.n_lock[j] for ch, _, j in chan]).astype(int)
        self.lo = np.array([bs[j].lo for _, bs, j in chan])
        self.hi = np.array([bs[j].hi for _, bs, j in chan])
        self.nominal = np.array([bs[j].nominal for _, bs, j in chan])
        self.tol = np.array([ch.edge_tol[j] for ch, _, j in chan])
        self.lock_on, self.lock_off = float(cfg.lock_on_db), float(cfg.lock_off_db)
        self.pen = float(cfg.fill_penalty_db)
        self.lam, self.fs_dec = c0.coarse_lambda, c0.fs_dec
        hp = [ch.hp for ch in chs]
        if any(h is None for h in hp):
            raise ValueError("the batched estimator needs the high-pass")
        self.hp = np.array(hp)  # (P, 5)
        nsec = len(c0.sos[0])
        self.sos = np.array([ch.sos[j] for ch, _, j in chan])  # (C, nsec, 5)
        ang = -2.0 * math.pi * np.arange(self.n_dft) / self.n_dft
        self.tw = np.cos(ang) + 1j * np.sin(ang)
        self.C, self.nsec = C, nsec
        Bn = batch
        self.idx = np.zeros(C, dtype=np.int64)
        self.dc = 0
        self.hs = np.zeros((2, Bn, P))
        self.fst = np.zeros((nsec, 2, Bn, C), dtype=complex)
        self.zring = np.zeros((Bn, C, int(self.lags.max())), dtype=complex)
        self.zpos = np.zeros(C, dtype=np.int64)
        L = int(self.n_lock.max())
        self.pring = np.zeros((Bn, C, L), dtype=complex)
        self.wring = np.zeros((Bn, C, L))
        self.ppos = np.zeros(C, dtype=np.int64)
        self.filled = -self.lags.copy()
        self.zprev = np.zeros((Bn, C), dtype=complex)
        self.r1 = np.zeros((Bn, C), dtype=complex)
        self.r_est = np.zeros((Bn, C), dtype=complex)
        self.p_est = np.zeros((Bn, C))
        self.r_lock = np.zeros((Bn, C), dtype=complex)
        self.p_lock = np.zeros((Bn, C))
        self.omega = np.broadcast_to(self.nominal, (Bn, C)).copy()
        self.lock = np.zeros((Bn, C), dtype=bool)
        self.snr = np.full((Bn, C), SNR_FLOOR_DB)  # EstimatorOutput.snr_db (lock-window band SNR)
        self._ar = np.arange(C)

    def _snr_db(self, r_abs: np.ndarray, p: np.ndarray) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            c = r_abs / p
            snr = (c - self.rho) / (1.0 - c)
            db = 10.0 * np.log10(np.where(snr > 1e-3, snr, 1.0))
        db = np.where(snr <= 1e-3, SNR_FLOOR_DB, np.minimum(db, SNR_CEIL_DB))
        db = np.where(c >= 1.0, SNR_CEIL_DB, db)
        return np.where(p <= 0.0, SNR_FLOOR_DB, db)

    def update(self, q: np.ndarray) -> bool:
        """One sample of the INS rates q (B, P); returns True at a decimated update."""
        i = self.idx + self.bins
        self.idx = np.where(i >= self.n_dft, i - self.n_dft, i)
        self.dc += 1
        if self.dc >= self.D:
            self.dc = 0
        b0, b1, b2, a1, a2 = (self.hp[:, i] for i in range(5))
        h1, h2 = self.hs
        v = b0 * q + h1
        self.hs[0] = b1 * q - a1 * v + h2
        self.hs[1] = b2 * q - a2 * v
        u = v[:, self.plane_of] * self.tw[self.idx]
        for s in range(self.nsec):
            b0, b1, b2, a1, a2 = (self.sos[:, s, i] for i in range(5))
            st0, st1 = self.fst[s]
            y = b0 * u + st0
            self.fst[s, 0] = b1 * u - a1 * y + st1
            self.fst[s, 1] = b2 * u - a2 * y
            u = y
        if self.dc == 0:
            self._decimated(u)
            return True
        return False

    def _decimated(self, z: np.ndarray) -> None:
        ar = self._ar
        zl = self.zring[:, ar, self.zpos]
        self.zring[:, ar, self.zpos] = z
        zp = self.zpos + 1
        self.zpos = np.where(zp >= self.lags, 0, zp)
        prod = z * zl.conj()
        pw = np.abs(prod)
        k = self.ppos
        ke = k - self.n_win
        ke = np.where(ke < 0, ke + self.n_lock, ke)
        r_est = self.r_est + prod - self.pring[:, ar, ke]
        p_est = self.p_est + pw - self.wring[:, ar, ke]
        r_lock = self.r_lock + prod - self.pring[:, ar, k]
        p_lock = self.p_lock + pw - self.wring[:, ar, k]
        self.pring[:, ar, k] = prod
        self.wring[:, ar, k] = pw
        k = k + 1
        for c in np.flatnonzero(k >= self.n_lock):  # wrapped: re-sum (as the scalar)
            k[c] = 0
            nl = self.n_lock[c]
            r_lock[:, c] = self.pring[:, c, :nl].sum(axis=1)
            p_lock[:, c] = self.wring[:, c, :nl].sum(axis=1)
            r_est[:, c] = self.pring[:, c, nl - self.n_win:nl].sum(axis=1)
            p_est[:, c] = self.wring[:, c, nl - self.n_win:nl].sum(axis=1)
        self.ppos = k
        self.r_est, self.p_est, self.r_lock, self.p_lock = r_est, p_est, r_lock, p_lock
        self.filled = np.where(self.filled < self.n_lock, self.filled + 1, self.filled)
        snr_est = self._snr_db(np.abs(r_est), p_est)
        snr_lock = self._snr_db(np.abs(r_lock), p_lock)
        self.snr = snr_lock
        prev = self.lock
        with np.errstate(divide="ignore"):
            need = self.lock_on + self.pen * np.log10(self.n_lock / np.maximum(self.filled, 1))
        acquire = (self.filled >= self.n_win) & (snr_lock >= need)
        locked = np.where(prev, snr_lock >= self.lock_off, acquire)
        om = self.centres + np.arctan2(r_est.imag, r_est.real) / self.tau
        r1 = self.lam * self.r1 + z * self.zprev.conj()
        self.zprev = z
        self.r1 = r1
        om1 = self.centres + np.arctan2(r1.imag, r1.real) * self.fs_dec
        inside = (self.lo - self.tol <= om1) & (om1 <= self.hi + self.tol)
        locked &= inside
        upd = locked & (snr_est >= self.lock_off)
        self.omega = np.where(upd, np.clip(om, self.lo, self.hi), self.omega)
        self.lock = locked

    def outputs(self) -> tuple[np.ndarray, np.ndarray]:
        """(omega_hat, lock), each (B, P, n_modes)."""
        B = self.omega.shape[0]
        return self.omega.reshape(B, self.P, self.nb), self.lock.reshape(B, self.P, self.nb)

    def snr_db(self) -> np.ndarray:
        """Band SNR (dB) as EstimatorOutput.snr_db, (B, P, n_modes)."""
        return self.snr.reshape(self.snr.shape[0], self.P, self.nb)
