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

import numpy as np

from flv_ros.core.errors import InputError
from flv_ros.core.subband.bands import Band
from flv_ros.core.subband.bank import (
    FilterBankMixin,
    band_gain,
    channel_prototype,
    highpass_sos,
    impulse_response,
    neighbour_tables,
    settle_count,
    twiddle_table,
)
from flv_ros.core.subband.lock import ACQ_TOL, FILL_PENALTY_DB, KEEP_TOL, LockMixin, snr_db_of
from flv_ros.core.subband.onset import FastOnsetMixin
from flv_ros.core.subband.output import EstimatorOutput
from flv_ros.core.subband.predictor import (
    EST_MARGIN_DB,
    PredictorMixin,
    annihilated_autocorrelation,
    annihilator,
    best_lag,
    lag_variance,
    level_specs,
    level_variance,
    noise_autocorrelation,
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
    window : float
        Estimation window of the predictor sums, s.
    lock_tw : float
        Time-bandwidth product ``T W_b`` of the lock window (``T`` >= ``window``).
    lock_on_db, lock_off_db : float
        Band-SNR thresholds (dB) to acquire and to keep lock.
    highpass : float or None
        High-pass corner, rad/s; ``None``: ``0.5 * min(lo)``; ``0``: no high-pass.
    passband_margin : float
        Channel low-pass cut-off relative to the band half-width, minus one.
    filter_order : int
        Order of the channel low-pass (even).
    decimation : int or None
        Decimation factor ``D``; ``None``: from the widest channel (step 2).
    grid : float
        DFT grid spacing of the channel centres, rad/s.
    on_lock_loss : {"hold", "nominal"}
        What ``omega_hat`` does after lock is lost.
    max_phase : float
        Largest predictor phase ``W tau`` allowed when choosing the lag, rad.
    fill_penalty_db : float
        Lock-threshold raise per decade of missing lock-window fill after a reset, dB.
    prototype : {"butter", "bessel"}
        Channel low-pass family.
    long_lags, long_windows : sequence of float
        Lags and maximum windows of the long-lag levels (step 3b), s.
    change_sigma : float
        Change-detector threshold (step 3b), standard deviations.
    annihilate : int
        FIR zeros on this many slowest decimated pole pairs ahead of the predictor
        (step 2b; 0: off).
    cancel : bool
        Neighbour cancellation (step 2b).
    fast : bool
        Fast onset path (step 6); needs ``cancel``.
    fast_tw : float
        Boxcar length of the fast channel times the band half-width (time-bandwidth).
    fast_window : float
        Sliding window of the fast sums, s.
    fast_jump_db, fast_on_db, fast_use_db : float
        Rise over the noise floor and fast band SNR (lag coherence) to acquire; band SNR
        over the noise floor to output the fast estimate, dB.
    fast_delay, fast_floor : float
        Delay and time constant of the noise-floor reference, s.
    fast_comb : float
        Largest comb lag of the fast path's rigid-body removal, s.
    fast_agree, fast_agree_tol : float
        Hand-over test to the main path: agreement time (s) and relative tolerance.
    reference : {None, "arx", "iv"}
        Input-output (actuator-referenced) estimate, step 7: ``None`` (default) ignores
        ``delta``; ``"arx"`` fits ``z[m] = a z[m-1] + sum_k b_k u[m-d-k]`` per band by
        exponentially weighted least squares; ``"iv"`` the instrumental-variable form
        (instruments: the delayed inputs).
    reference_inputs : int
        Number of input taps ``n_b`` of the per-band model (step 7).
    reference_delay : int
        First input lag ``d`` (decimated samples; 1: the plant's transport delay and
        servo put the response of ``u`` at least one decimated sample later).
    reference_memory : float
        Time constant of the forgetting factor of the input-output fit, s.
    reference_max_sigma : float
        Gate of the input-output estimate: its predicted standard deviation relative to
        the band centre (step 7).
    """

    def __init__(
        self,
        bands: Sequence[Band],
        fs: float = 500.0,
        *,
        window: float = 0.5,
        lock_tw: float = 25.0,
        lock_on_db: float = 9.0,
        lock_off_db: float = 4.0,
        highpass: float | None = None,
        passband_margin: float = 0.25,
        filter_order: int = 4,
        decimation: int | None = None,
        grid: float = 0.5,
        on_lock_loss: str = "hold",
        max_phase: float = 2.2,
        fill_penalty_db: float = FILL_PENALTY_DB,
        prototype: str = "butter",
        long_lags: Sequence[float] = (0.5, 1.5),
        long_windows: Sequence[float] = (1.5, 4.0),
        change_sigma: float = 4.5,
        annihilate: int = 0,
        cancel: bool = True,
        fast: bool = True,
        fast_tw: float = 1.4,
        fast_window: float = 0.11,
        fast_jump_db: float = 15.0,
        fast_on_db: float = 8.0,
        fast_use_db: float = 30.0,
        fast_delay: float = 0.6,
        fast_floor: float = 2.0,
        fast_comb: float = 0.088,
        fast_agree: float = 0.22,
        fast_agree_tol: float = 0.01,
        reference: str | None = None,
        reference_inputs: int = 3,
        reference_delay: int = 1,
        reference_memory: float = 2.0,
        reference_max_sigma: float = 0.01,
    ) -> None:
        bands = tuple(bands)
        if not bands or not all(isinstance(b, Band) for b in bands):
            raise InputError("need a non-empty sequence of Band", source="bands")
        if not (isinstance(fs, (int, float)) and math.isfinite(fs) and fs > 0):
            raise InputError(f"fs must be a positive number, got {fs!r}", source="fs")
        fs = float(fs)
        nyq = math.pi * fs
        for j, b in enumerate(bands):
            if b.hi >= 0.8 * nyq:
                raise InputError(
                    f"band {j + 1} upper limit {b.hi:g} rad/s is too close to Nyquist "
                    f"({nyq:g} rad/s)",
                    source="bands",
                )
            if j and b.lo < bands[j - 1].hi:
                raise InputError(
                    f"bands {j} and {j + 1} overlap or are not in increasing order",
                    source="bands",
                )
        if not window > 0.0:
            raise InputError("need window > 0", source="window")
        if not lock_tw > 0.0:
            raise InputError("need lock_tw > 0", source="lock_tw")
        if lock_off_db > lock_on_db:
            raise InputError("need lock_off_db <= lock_on_db", source="lock_off_db")
        if filter_order < 2 or filter_order % 2:
            raise InputError("filter_order must be even and >= 2", source="filter_order")
        if on_lock_loss not in ("hold", "nominal"):
            raise InputError("on_lock_loss must be 'hold' or 'nominal'", source="on_lock_loss")
        if grid <= 0:
            raise InputError("grid must be positive", source="grid")
        long_lags = tuple(float(v) for v in long_lags)
        long_windows = tuple(float(v) for v in long_windows)
        if len(long_lags) != len(long_windows) or not all(
            v > 0 for v in long_lags + long_windows
        ):
            raise InputError(
                "long_lags and long_windows need equal lengths and positive values",
                source="long_lags",
            )
        if not change_sigma > 0:
            raise InputError("need change_sigma > 0", source="change_sigma")
        self.change_sigma = float(change_sigma)
        if not (fast_tw > 0 and fast_window > 0 and fast_delay > 0 and fast_floor > 0):
            raise InputError("fast_tw, fast_window, fast_delay and fast_floor must be positive",
                             source="fast_tw")

        self.bands = bands
        self.fs = fs
        self.n_modes = len(bands)
        self.window = float(window)
        self.lock_tw = float(lock_tw)
        self.lock_on_db = float(lock_on_db)
        self.lock_off_db = float(lock_off_db)
        self.on_lock_loss = on_lock_loss
        self.fill_penalty_db = float(fill_penalty_db)

        # --- DFT grid and twiddle table (step 2)
        n_dft = max(8, int(round(2.0 * math.pi * fs / grid)))
        self.n_dft = n_dft
        self._twiddle = twiddle_table(n_dft)
        bin_w = 2.0 * math.pi * fs / n_dft
        self.bins = tuple(int(round(0.5 * (b.lo + b.hi) / bin_w)) for b in bands)
        self.centres = tuple(k * bin_w for k in self.bins)

        # --- high-pass (step 1)
        hp = 0.5 * min(b.lo for b in bands) if highpass is None else float(highpass)
        if hp < 0 or hp >= min(b.lo for b in bands):
            raise InputError("highpass corner must be in [0, min(lo))", source="highpass")
        self.highpass = hp
        sos_hp, self._hp = highpass_sos(hp, nyq)

        # --- channel prototypes
        self.half_width = tuple(
            max(b.hi - c, c - b.lo) for b, c in zip(bands, self.centres, strict=True)
        )
        cut = [w * (1.0 + passband_margin) for w in self.half_width]
        if decimation is None:
            decimation = max(1, int(2.0 * math.pi * fs // (10.0 * max(cut))))
        if int(decimation) < 1:
            raise InputError("decimation must be >= 1", source="decimation")
        self.decimation = d = int(decimation)
        self._sos: list[list[tuple[float, float, float, float, float]]] = []
        lags, rho_n, gain_tables, r_decs, settles = [], [], [], [], []
        r_ws, ann, kappa_tabs = [], [], []
        if annihilate not in (0, 1, 2):
            raise InputError("annihilate must be 0, 1 or 2", source="annihilate")
        self.n_window = max(2, int(round(window * fs / d)))
        self.n_lock = tuple(
            max(self.n_window, int(round(lock_tw / w * fs / d))) for w in self.half_width
        )
        self.lock_window = tuple(n * d / fs for n in self.n_lock)
        for j, b in enumerate(bands):
            sos = channel_prototype(prototype, filter_order, cut[j], nyq)
            self._sos.append([
                (float(s[0]), float(s[1]), float(s[2]), float(s[4]), float(s[5])) for s in sos
            ])
            # noise autocorrelation of the channel from its impulse response
            h = impulse_response(sos, fs, cut[j])
            energy = float(np.dot(h, h))
            max_lag = max(1, int(max_phase / (self.half_width[j] * d / fs)))
            kmax = min((h.size - 1) // d, 400)
            r_dec = noise_autocorrelation(h, energy, d, kmax)
            r_decs.append(r_dec)
            # transient annihilator: FIR zeros on the slowest decimated pole pair(s)
            a_w = annihilator(sos, d, annihilate)
            ann.append(tuple(float(v) for v in a_w[1:]))
            # autocorrelation of the annihilated channel noise at decimated lags
            r_w, noise_gain = annihilated_autocorrelation(r_dec, a_w, kmax)
            r_ws.append(r_w)
            lag, rho = best_lag(r_w, max_lag)
            lags.append(lag)
            rho_n.append(rho)
            settles.append(settle_count(h, energy, d))
            # gain of high-pass x channel low-pass across the band, for the amplitude
            step_g, g, g_ann = band_gain(sos, sos_hp, b, self.centres[j], fs, d, a_w)
            # band SNR of the plain channel = band SNR of the annihilated one * kappa
            kappa_tabs.append([float(v) for v in 10.0 * np.log10(noise_gain / g_ann**2)])
            gain_tables.append((float(b.lo), step_g, [float(v) for v in g]))
        # acquisition edge tolerance of the coarse in-band test (step 4); with the
        # neighbour cancellation a mode at a band edge next to a neighbour reads up to
        # ~3.7 % of the width outside (75 rad/s next to 60: 73.35), so 5 %
        self._edge_tol = tuple((ACQ_TOL if cancel else 0.02) * (b.hi - b.lo) for b in bands)
        self._fs_dec = fs / d
        self._coarse_lambda = math.exp(-d / (fs * window))
        self.lags = tuple(lags)
        self.rho_n = tuple(rho_n)
        self.tau = tuple(lag * d / fs for lag in lags)
        self._gain = gain_tables
        self._kappa_db = kappa_tabs
        # --- neighbour cancellation: channel b subtracts channel c's output times
        # H_b(w - c_b) / H_c(w - c_c) at c's estimated frequency w (step 2b)
        self.cancel = bool(cancel) and self.n_modes > 1
        self._ratio, self._hown = neighbour_tables(bands, self.centres, self._sos, fs,
                                                   self.cancel)
        self.annihilator = tuple(ann)
        # --- long-lag levels (variable window), their variance tables (step 3b)
        fs_d = fs / d
        self.levels: list[tuple[tuple[int, int], ...]] = []
        self._lvl_var: list[list[tuple[list[float], list[float], float]]] = []
        self._var0: list[tuple[float, float, float]] = []
        for j in range(self.n_modes):
            specs = level_specs(lags[j], long_lags, long_windows, fs_d)
            self.levels.append(specs)
            self._lvl_var.append(level_variance(r_decs[j], specs, d, fs))
            lin0, nn0 = lag_variance(r_ws[j], lags[j], self.n_window)
            self._var0.append((lin0[-1], nn0[-1], 1.0 / self.tau[j] ** 2))
        # after a gap (rejected sample at a decimation instant) the output is held while
        # the channel transient and the short window clear
        self._n_hold = tuple(lags[j] + self.n_window + settles[j] for j in range(self.n_modes))
        # start-up exclusion and lock hysteresis (step 4) belong to the cancelling
        # estimator: with cancel=False steps 1-4 stay as flv_ros.core.batch reproduces them
        self._settle_n = tuple(settles) if cancel else (0,) * self.n_modes
        self._keep_tol = KEEP_TOL if cancel else None
        self._hist_len = tuple(max(k for k, _ in sp) + 1 for sp in self.levels)
        # --- fast path (step 6); it relies on the separation of the
        # neighbours, so it is part of the cancelling estimator (cancel=False: off)
        self.fast = bool(fast) and bool(cancel)
        self._init_fast(fast_tw, fast_window, fast_jump_db, fast_on_db, fast_use_db,
                        fast_delay, fast_floor, max_phase, fast_comb, fast_agree, fast_agree_tol)
        # --- input-output reference (step 7)
        self._init_reference(reference, reference_inputs, reference_delay, reference_memory,
                             reference_max_sigma, settles)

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
        self._snr_db = [-30.0] * nb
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
        if locked and fl > 0:
            # fast period after an acquisition: the transient-free fast estimate
            om, fl = self._fast_period(j, om, fl)
            if om < band.lo:
                om = band.lo
            elif om > band.hi:
                om = band.hi
            self._omega[j] = om
            self._ever_locked[j] = True
            level = -1
        elif locked and snr_est >= self.lock_off_db:
            om = om_best
            if om < band.lo:
                om = band.lo
            elif om > band.hi:
                om = band.hi
            self._omega[j] = om
            self._ever_locked[j] = True
        elif was and self.on_lock_loss == "nominal":
            self._omega[j] = band.nominal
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
