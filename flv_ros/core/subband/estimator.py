r"""The sub-band DFT adaptive estimator of the bending frequencies (DESIGN §3), composed.

Inputs, outputs and the determinism guarantee (plain Python float/complex arithmetic,
no clock, no randomness) are stated in :mod:`flv_ros.core.estimator`, the public entry
point.

Per sample, :class:`SubbandEstimator` runs the high-pass and the channels (steps 1-2,
:mod:`~flv_ros.core.subband.bank`); at each decimation instant the neighbour cancellation
(2b), the fast path (6, :mod:`~flv_ros.core.subband.onset`), then per band the predictor
sums (3, :mod:`~flv_ros.core.subband.predictor`), the band SNR and lock (4,
:mod:`~flv_ros.core.subband.lock`), the long levels (3b) or the fast estimate, the
amplitude (5, below), and the input-output fit (7, :mod:`~flv_ros.core.subband.reference`).
The equations of each step are in the docstring of its module.

5. **Amplitude.**  ``A_hat = 2 sqrt(|R_b|/M) / |H_hp(omega_hat) H_b(omega_hat -
   omega_c,b)|`` (the tone's complex amplitude is ``A/2`` after demodulation; the
   filter gain is tabulated at construction), with the cancellation's factor
   ``|H_b - sum_c rho_bc H_c| / |H_b|`` on the own tone (step 2b) and the annihilator's
   gain (step 3) when they are on; the gain is taken at the estimate before the update.

Non-finite input samples are rejected: the sample clock advances (the sample is
missing, not absent in time, so the demodulator phase stays aligned) but no filter,
window or estimate state changes; the last output is returned with ``rejected``
incremented.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from flv_ros.core.errors import InputError
from flv_ros.core.subband.bands import Band
from flv_ros.core.subband.bank import FilterBankMixin, neighbour_tables
from flv_ros.core.subband.config import DEFAULT_CONFIG, EstimatorConfig
from flv_ros.core.subband.design import check_bands, design_channels
from flv_ros.core.subband.lock import KEEP_TOL, SNR_FLOOR_DB, LockMixin, snr_db_of
from flv_ros.core.subband.onset import FastOnsetMixin
from flv_ros.core.subband.output import EstimatorOutput
from flv_ros.core.subband.predictor import (
    EST_MARGIN_DB,
    PredictorMixin,
    lag_variance,
    level_specs,
    level_variance,
)
from flv_ros.core.subband.reference import InputOutputMixin

__all__ = ["SubbandEstimator"]


class SubbandEstimator(FilterBankMixin, PredictorMixin, LockMixin, FastOnsetMixin,
                       InputOutputMixin):
    """Streaming sub-band DFT adaptive estimator (steps 1-7 of :mod:`flv_ros.core.estimator`).

    Parameters
    ----------
    bands : sequence of Band
        One band per mode, in increasing frequency, not overlapping.
    fs : float
        Sample rate, Hz.
    config : EstimatorConfig, optional
        The options (:class:`~flv_ros.core.subband.config.EstimatorConfig`; default: its
        defaults).
    **options
        Fields of the config to replace (keyword construction, e.g. ``reference="arx"``).
    """

    def __init__(
        self,
        bands: Sequence[Band],
        fs: float = 500.0,
        config: EstimatorConfig | None = None,
        **options: Any,
    ) -> None:
        cfg = DEFAULT_CONFIG if config is None else config
        if options:
            cfg = cfg.with_options(**options)
        self.config = cfg
        bands, fs = check_bands(bands, fs)
        self.change_sigma = float(cfg.change_sigma)
        self.bands = bands
        self.fs = fs
        self.n_modes = len(bands)
        self.window = float(cfg.window)
        self.lock_tw = float(cfg.lock_tw)
        self.lock_on_db = float(cfg.lock_on_db)
        self.lock_off_db = float(cfg.lock_off_db)
        self.fill_penalty_db = float(cfg.fill_penalty_db)
        # --- grid, high-pass, channels and their noise tables (steps 1-3, 5)
        ch = design_channels(bands, fs, cfg)
        self.n_dft, self._twiddle, self.bins, self.centres = (ch.n_dft, ch.twiddle, ch.bins,
                                                              ch.centres)
        self.highpass, self._hp, self.half_width = ch.highpass, ch.hp, ch.half_width
        self.decimation = d = ch.decimation
        self._sos, self.n_window, self.n_lock = ch.sos, ch.n_window, ch.n_lock
        lags, r_decs, r_ws, settles = ch.lags, ch.r_dec, ch.r_w, ch.settles
        self._edge_tol, self._fs_dec, self._coarse_lambda = (ch.edge_tol, ch.fs_dec,
                                                             ch.coarse_lambda)
        self.lags = lags
        self.rho_n = ch.rho_n
        self.tau = tuple(lag * d / fs for lag in lags)
        self._gain = ch.gain
        self._kappa_db = ch.kappa_db
        # --- neighbour cancellation: channel b subtracts channel c's output times
        # H_b(w - c_b) / H_c(w - c_c) at c's estimated frequency w (step 2b)
        self.cancel = bool(cfg.cancel) and self.n_modes > 1
        self._ratio, self._hown = neighbour_tables(bands, self.centres, self._sos, fs,
                                                   self.cancel)
        self.annihilator = ch.annihilator
        # --- long-lag levels (variable window), their variance tables (step 3b)
        fs_d = fs / d
        self.levels: list[tuple[tuple[int, int], ...]] = []
        self._lvl_var: list[list[tuple[list[float], list[float], float]]] = []
        self._var0: list[tuple[float, float, float]] = []
        for j in range(self.n_modes):
            specs = level_specs(lags[j], cfg.long_lags, cfg.long_windows, fs_d)
            self.levels.append(specs)
            self._lvl_var.append(level_variance(r_decs[j], specs, d, fs))
            lin0, nn0 = lag_variance(r_ws[j], lags[j], self.n_window)
            self._var0.append((lin0[-1], nn0[-1], 1.0 / self.tau[j] ** 2))
        # after a gap (rejected sample at a decimation instant) the output is held while
        # the channel transient and the short window clear
        self._n_hold = tuple(lags[j] + self.n_window + settles[j] for j in range(self.n_modes))
        # start-up exclusion and lock hysteresis (step 4) belong to the cancelling
        # estimator: with cancel=False steps 1-4 stay as flv_ros.core.batch reproduces them
        self._settle_n = tuple(settles) if cfg.cancel else (0,) * self.n_modes
        self._keep_tol = KEEP_TOL if cfg.cancel else None
        self._hist_len = tuple(max(k for k, _ in sp) + 1 for sp in self.levels)
        # --- fast path (step 6); it relies on the separation of the
        # neighbours, so it is part of the cancelling estimator (cancel=False: off)
        self.fast = bool(cfg.fast) and bool(cfg.cancel)
        self._init_fast(cfg)
        # --- input-output reference (step 7)
        self._init_reference(cfg, settles)

        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Return to the initial state (nominal estimates, no lock, zero counters)."""
        nb = self.n_modes
        self._n = 0
        self._last_dec_n = 0
        self._dcount = 0
        self._idx = [0] * nb
        self._hs1 = 0.0
        self._hs2 = 0.0
        self._fs_state = [[0j, 0j] * len(self._sos[j]) for j in range(nb)]
        self._y = [0j] * nb
        self._zring = [[0j] * self.lags[j] for j in range(nb)]
        self._zpos = [0] * nb
        self._pring = [[0j] * self.n_lock[j] for j in range(nb)]
        self._wring = [[0.0] * self.n_lock[j] for j in range(nb)]
        self._ppos = [0] * nb
        self._zprev = [0j] * nb
        self._coarse = [b.nominal for b in self.bands]
        self._ratio_now = [[0j] * len(self._ratio[j]) for j in range(nb)]
        self._zpast = [[0j] * len(self.annihilator[j]) for j in range(nb)]
        self._r1 = [0j] * nb
        self._filled = [-lag - n for lag, n in zip(self.lags, self._settle_n, strict=True)]
        self._startup = list(self._settle_n)  # start-up products left out (step 4)
        self._r_est = [0j] * nb
        self._p_est = [0.0] * nb
        self._r_lock = [0j] * nb
        self._p_lock = [0.0] * nb
        self._omega = [b.nominal for b in self.bands]
        self._amp = [0.0] * nb
        self._lock = [False] * nb
        self._ever_locked = [False] * nb
        self._snr_db = [SNR_FLOOR_DB] * nb
        self._rejected = 0
        self._out: EstimatorOutput | None = None
        self._hist = [[0j] * self._hist_len[j] for j in range(nb)]
        self._hpos = [0] * nb
        self._nsince = [0] * nb
        self._lring = [[[0j] * m for _, m in self.levels[j]] for j in range(nb)]
        self._lpos = [[0] * len(self.levels[j]) for j in range(nb)]
        self._lcnt = [[0] * len(self.levels[j]) for j in range(nb)]
        self._lsum = [[0j] * len(self.levels[j]) for j in range(nb)]
        self._hold = [0] * nb  # output held while nsince <= hold (after a gap)
        self._level = [-1] * nb  # level in use: -1 the short window, else a long level
        self.changes = [0] * nb
        self._reset_fast()
        self._reset_reference()

    @property
    def rejected(self) -> int:
        """Number of non-finite samples rejected since the last reset."""
        return self._rejected

    def state_snapshot(self) -> tuple:
        """A deep copy of the numerical state (filters, windows, estimates), for tests."""
        return (
            self._hs1, self._hs2,
            [list(s) for s in self._fs_state], list(self._y),
            [list(r) for r in self._zring], list(self._zpos),
            [list(r) for r in self._pring], [list(r) for r in self._wring], list(self._ppos),
            list(self._zprev), list(self._r1), [list(v) for v in self._zpast],
            list(self._coarse), [list(v) for v in self._ratio_now],
            list(self._r_est), list(self._p_est), list(self._r_lock), list(self._p_lock),
            list(self._omega), list(self._amp), list(self._lock), list(self._snr_db),
            [list(r) for r in self._hist], list(self._hpos), list(self._nsince),
            [[list(r) for r in rr] for rr in self._lring], [list(v) for v in self._lpos],
            [list(v) for v in self._lcnt], [list(v) for v in self._lsum], list(self._level),
            list(self._hold),
            list(self._facc), [list(r) for r in self._fr1], [list(r) for r in self._fr2],
            [list(r) for r in self._fc1], [list(r) for r in self._fc2],
            [list(r) for r in self._fv], [list(r) for r in self._fsum],
            [list(r) for r in self._fpw], list(self._ffloor), list(self._fleft),
            list(self._fcol), self._factive,
        )

    def _output(self) -> EstimatorOutput:
        out = self._out
        if out is None:
            omega = self._omega
            if self.reference is not None:
                omega = self._with_reference(omega)
            arrays = (
                np.array(omega, dtype=float),
                np.array(self._amp, dtype=float),
                np.array(self._lock, dtype=bool),
                np.array(self._snr_db, dtype=float),
            )
            for a in arrays:
                a.flags.writeable = False
            out = EstimatorOutput(*arrays, rejected=self._rejected)
            self._out = out
        return out

    # ------------------------------------------------------------------ hot path
    def update(self, q: float, delta: float | None = None) -> EstimatorOutput:
        """Process one sample of the INS rate.

        Parameters
        ----------
        q : float
            INS rate, rad/s.  A non-finite value is rejected (module docstring).
        delta : float or None
            Actuator command (or deflection), rad.  Unused unless the estimator was built
            with ``reference`` (step 7, :mod:`flv_ros.core.subband.reference`); then a
            non-finite value rejects the sample like a non-finite ``q``, and ``None`` (no
            command for this sample) restarts the input-output fit at the next decimation
            instant.

        Returns
        -------
        EstimatorOutput
            The estimates after this sample (the same object until they change).
        """
        x = float(q)
        n_dft = self.n_dft
        self._n += 1
        bins = self.bins
        idx = self._idx
        nb = self.n_modes
        for j in range(nb):  # the sample clock advances even for a rejected sample
            i = idx[j] + bins[j]
            idx[j] = i - n_dft if i >= n_dft else i
        dc = self._dcount + 1
        if dc >= self.decimation:
            dc = 0
        self._dcount = dc
        ref = self.reference is not None and delta is not None
        if self.reference is not None and delta is None:
            self._ref_gap = True  # a sample without delta: the fit restarts (step 7)
        if ref:
            dv = float(delta)
            if not math.isfinite(dv):
                x = dv  # rejected below: the reference must not see a gap either
        if not math.isfinite(x):
            self._rejected += 1
            self._out = None
            return self._output()
        if ref:
            self._reference_filter(dv)
        fast = self._factive
        ys = self._filter_bank(x, fast)
        if dc == 0:
            # a rejected sample at a decimation instant leaves a gap in the decimated
            # sequence: the long lags would span one more interval than assumed
            gap = self._n - self._last_dec_n != self.decimation
            self._last_dec_n = self._n
            zs = self._cancel_neighbours(ys) if self.cancel else ys
            if fast:
                self._fast_step(gap)
            for j in range(nb):
                if gap:
                    self._restart_levels(j)
                    self._hold[j] = self._n_hold[j]
                self._decimated_update(j, zs[j])
            if ref:
                self._reference_step(zs, gap)
            if self.fast:
                self._fast_schedule(fast)
            self._out = None
        return self._output()

    def _decimated_update(self, j: int, z: complex) -> None:
        """Steps 3-6 of band ``j`` at a decimation instant (``z = z_b[m]``)."""
        r_est, p_est, r_lock, p_lock = self._window_sums(j, z)
        n_lock = self.n_lock[j]
        n_win = self.n_window
        rho_n = abs(self.rho_n[j])
        a_est = abs(r_est)
        filled = self._filled[j]
        if filled < n_lock:
            filled += 1
            self._filled[j] = filled
        band = self.bands[j]
        lo_g, step_g, table = self._gain[j]
        pos = (self._omega[j] - lo_g) / step_g
        i0 = int(pos)
        if i0 >= len(table) - 1:
            i0 = len(table) - 2
        elif i0 < 0:
            i0 = 0
        frac = pos - i0
        gain = table[i0] + frac * (table[i0 + 1] - table[i0])
        kt = self._kappa_db[j]
        kap = kt[i0] + frac * (kt[i0 + 1] - kt[i0])
        snr_est = snr_db_of(a_est, p_est, rho_n) + kap
        snr_lock = snr_db_of(abs(r_lock), p_lock, rho_n) + kap
        self._snr_db[j] = snr_lock
        was = self._lock[j]
        fast = self.fast
        fl = self._fleft[j] if fast else 0
        locked, fast_acq = self._lock_test(j, z, snr_lock, filled, fl)
        centre = self.centres[j]
        om = centre + math.atan2(r_est.imag, r_est.real) / self.tau[j]
        if locked and not was:
            self._restart_levels(j)  # acquisition is a change: long levels start afresh
            if fast:
                fl = self._fast_period_start(j)
        om_best, level = self._long_levels(j, z, om, max(snr_lock, snr_est - EST_MARGIN_DB))
        in_fast = locked and fl > 0
        if in_fast:
            # fast period after an acquisition: the transient-free fast estimate
            om, fl = self._fast_period(j, om, fl)
            level = -1
        if in_fast or (locked and snr_est >= self.lock_off_db):
            om = om if in_fast else om_best
            if om < band.lo:
                om = band.lo
            elif om > band.hi:
                om = band.hi
            self._omega[j] = om
            self._ever_locked[j] = True
        if fast:
            if not locked:
                fl = 0
            self._fleft[j] = fl
        self._lock[j] = locked
        self._level[j] = level if locked else -1
        # amplitude (gain at the estimate before this update), with the neighbour
        # cancellation's effect on the own tone
        if self.cancel:
            gain = self._cancelled_gain(j, gain, i0, frac)
        self._amp[j] = 2.0 * math.sqrt(a_est / n_win) / gain if gain > 0 else 0.0

    # ------------------------------------------------------------------ batch
    def process(
        self, q: Sequence[float] | np.ndarray, delta: Sequence[float] | np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        """Run :meth:`update` over a record (exactly the per-sample loop).

        Returns
        -------
        dict
            ``omega_hat``, ``amplitude``, ``snr_db`` (n, n_modes) float, ``lock`` (n,
            n_modes) bool and ``rejected`` (n,) int, one row per sample.
        """
        q = np.asarray(q, dtype=float)
        n, m = q.size, self.n_modes
        omega = np.empty((n, m))
        amp = np.empty((n, m))
        lock = np.empty((n, m), dtype=bool)
        snr = np.empty((n, m))
        rej = np.empty(n, dtype=np.int64)
        upd = self.update
        last = None
        dl = None if delta is None else np.asarray(delta, dtype=float).tolist()
        if dl is not None and len(dl) != n:
            raise InputError(f"delta has {len(dl)} samples, q has {n}", source="delta")
        for i, qi in enumerate(q.tolist()):
            out = upd(qi) if dl is None else upd(qi, dl[i])
            if out is not last:
                last = out
                row = (out.omega_hat, out.amplitude, out.lock, out.snr_db, out.rejected)
            omega[i], amp[i], lock[i], snr[i], rej[i] = row
        return {"omega_hat": omega, "amplitude": amp, "lock": lock, "snr_db": snr,
                "rejected": rej}
