r"""Frequency tracker: the estimator's tracked frequency omega_track, per plane and mode.

The sub-band estimate omega_hat (:mod:`flv_ros.core.subband.estimator`) is what a short
window of the rate says; in the closed loop that is not good enough: once the control
suppresses a mode its content falls toward the noise floor, its band SNR under the lock
threshold, and the locked estimate is biased by the tilted floor of the wide band
(the dual-control tension, docs/estimator.md).  The tracker turns the sub-band output
(omega_hat, lock, band SNR) and the rate itself into the frequency the control acts at,
on arrays (..., 3) (one plane, or a batch of planes), one call per tick:

1. **First lock** (:mod:`flv_ros.core.subband.first_lock`): at the first lock of a mode
   the peak of the periodogram of the tracker's own record of the high-passed rate x
   (the last ``refine_window_s``) sets the frequency; a record without a prominent line
   refuses the lock, retried after ``refine_retry_s``.  First locks are taken only on a
   fixed grid of the record (every ``refine_every_s``).
2. **Held ratio.**  The frequency is held as the ratio r = omega / omega_nom(t) to the
   model's modal-frequency schedule (``set_nominal`` at every model refresh) and
   propagated, omega_track = r omega_nom(t), so it follows the burn while unlocked.
3. **Ratio filter.**  A locked sample with band SNR >= ``snr_gate_db`` moves the ratio,
   r <- r + (dt / ratio_tau_s)(omega_hat / omega_nom - r).
4. **Frequency-locked loop** (otherwise, once acquired and ``fll_holdoff_s + fll_avg_s``
   after the first lock).  The tracker demodulates x at omega_track,
   v = x e^{-j phi}, phi[k] = phi[k-1] + omega_track dt, passes v through two narrow
   one-pole stages (a_f = 1 - exp(-b omega_track dt), b = ``fll_bandwidth_ratio``),
   averages the lag-1 product of the second stage over ``fll_avg_s``,
   R <- R + (dt / fll_avg_s)(w[k] w*[k-1] - R), and integrates its angle::

       r <- clip(r + (dt / fll_tau_s) (arg R / dt) / omega_nom,  1 -+ ratio_limit)

   arg R / dt is the offset omega_true - omega_track of the dominant residual within
   +-b omega_track: the fixed point is the centroid of the closed-loop residual inside
   the narrow window, i.e. the damped closed-loop mode (with the wide band-pass itself
   as the discriminator the centroid is dominated by the floor).

Before its first lock a mode is not acquired and omega_track is the sub-band omega_hat.
Missing or rejected input samples are held (zero-order hold of the last accepted rate),
as the controller holds its measurement.  Everything is a deterministic function of the
rate samples and the sub-band output.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flv_ros.core.filters import butter_highpass2
from flv_ros.core.subband.first_lock import refine_buffer_len, refine_first_lock

N_MODES = 3


@dataclass(frozen=True)
class TrackerDesign:
    """Tuning of the frequency tracker (module docstring).

    Attributes
    ----------
    highpass_rad_s : float
        Corner of the tracker's 2nd-order Butterworth high-pass of the rate, rad/s.
    ratio_tau_s : float
        Time constant of the ratio filter, s (0: a good sample sets the ratio).
    snr_gate_db : float
        Band SNR (dB) below which a locked estimate does not move the ratio.
    fll_bandwidth_ratio : float
        b: the FLL's narrow stages have bandwidth b omega_track (0: no FLL).
    fll_avg_s, fll_tau_s : float
        Averaging time of the discriminator and integration time constant of the FLL, s.
    fll_holdoff_s : float
        After a first lock the discriminator restarts empty; its first ``fll_holdoff_s``
        (the demodulation jump settling) are not averaged, and it is not listened to
        until the average has filled for a further ``fll_avg_s``.
    ratio_limit : float
        The FLL keeps the held ratio in [1 - limit, 1 + limit].
    refine_window_s, refine_span, refine_decimate, refine_grid : float, float, int, int
        First-lock periodogram (:mod:`flv_ros.core.subband.first_lock`): the last
        ``refine_window_s`` of the high-passed rate, every ``refine_decimate``-th sample,
        Hann-windowed; its DFT on a grid of step 2 ``refine_span`` / (``refine_grid`` - 1)
        (relative) over omega_hat (1 +- ``refine_span``) (window 0: off).
    refine_min_s : float
        No first lock on a record shorter than this, s.
    refine_agree : float
        A peak farther than this (relative) from omega_hat refuses the lock (0: off).
    refine_prominence_db, refine_retry_s : float
        A peak less than ``refine_prominence_db`` above the median of the span is no line:
        the lock is refused and retried after ``refine_retry_s`` (s).
    refine_every_s : float
        First locks are taken only every ``refine_every_s`` of the record, s.
    """

    highpass_rad_s: float = 8.0
    ratio_tau_s: float = 2.0
    snr_gate_db: float = 20.0
    fll_bandwidth_ratio: float = 0.08
    fll_avg_s: float = 2.0
    fll_tau_s: float = 6.0
    fll_holdoff_s: float = 1.0
    ratio_limit: float = 0.35
    refine_window_s: float = 8.0
    refine_span: float = 0.25
    refine_decimate: int = 4
    refine_grid: int = 101
    refine_min_s: float = 2.0
    refine_prominence_db: float = 10.0
    refine_agree: float = 0.06
    refine_retry_s: float = 0.5
    refine_every_s: float = 0.1


DEFAULT_TRACKER = TrackerDesign()


def highpass_step(coef: tuple, h: np.ndarray, rate: Any) -> Any:
    """One sample of the biquad high-pass ``coef`` (direct form II transposed) on the
    state ``h`` (2, ...), advanced in place: x = b0 u + h1, h1 <- b1 u - a1 x + h2,
    h2 <- b2 u - a2 x."""
    b0, b1, b2, a1, a2 = coef
    h1, h2 = h[0], h[1]
    x = b0 * rate + h1
    h[0] = b1 * rate - a1 * x + h2
    h[1] = b2 * rate - a2 * x
    return x


def demodulate(phi: np.ndarray, omega: np.ndarray, dt: float, x: Any
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Advance the phase phi <- phi + omega dt (wrapped to (-pi, pi] once) and demodulate
    x (...) at it: (phi, rot = e^{j phi}, v = x e^{-j phi}) (..., 3)."""
    phi = phi + omega * dt
    phi = np.where(phi > math.pi, phi - 2.0 * math.pi, phi)
    # exp(j phi) = exp(0) (cos phi + j sin phi): the same bits as the two real calls
    # (libm's cexp is its sincos times 1), in one call
    rot = np.exp(1j * phi)
    return phi, rot, np.asarray(x)[..., None] * rot.conj()


@dataclass
class TrackerState:
    """State of the tracker over planes of leading shape ``lead`` (arrays (..., 3)).

    ``nominal`` (the model's modal frequencies, rad/s) is set at each model refresh.
    """

    design: TrackerDesign
    dt: float
    lead: tuple[int, ...] = ()
    nominal: np.ndarray | None = None
    hp: tuple = field(init=False)  # the high-pass coefficients
    h: np.ndarray = field(init=False)  # (2, ...) high-pass state
    ratio: np.ndarray = field(init=False)  # omega_track / nominal (nan: never locked)
    phi: np.ndarray = field(init=False)  # demodulation phase, rad
    fw: np.ndarray = field(init=False)  # FLL: the 2 narrow stages (the 2nd: w[k-1])
    fr: np.ndarray = field(init=False)  # FLL: averaged lag-1 product
    buf: np.ndarray = field(init=False)  # ring of the high-passed rate (first lock)
    bi: int = field(init=False)  # samples written to the ring so far
    retry: np.ndarray = field(init=False)  # wait before the next first-lock attempt, s
    fll_wait: np.ndarray = field(init=False)  # FLL hold-off left after the first lock, s

    def __post_init__(self) -> None:
        self.hp = butter_highpass2(self.design.highpass_rad_s, self.dt)
        self.reset()

    def reset(self) -> None:
        """Back to the state before the first tick (the nominal frequencies are kept)."""
        sh = tuple(self.lead) + (N_MODES,)
        self.h = np.zeros((2,) + tuple(self.lead))
        self.ratio = np.full(sh, np.nan)
        self.phi = np.zeros(sh)
        self.fw = np.zeros((2,) + sh, dtype=complex)
        self.fr = np.zeros(sh, dtype=complex)
        self.buf = np.zeros(tuple(self.lead) + (refine_buffer_len(self.design, self.dt),))
        self.bi = 0
        self.retry = np.zeros(sh)
        self.fll_wait = np.zeros(sh)

    def set_nominal(self, nominal: np.ndarray) -> None:
        """The model's modal frequencies (..., 3), rad/s, from this tick on."""
        self.nominal = nominal


def track_tick(st: TrackerState, rate: Any, w_hat: np.ndarray, lock: np.ndarray,
               snr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One tick of the tracker on arrays (..., 3) (one plane or a batch).

    Parameters
    ----------
    st : TrackerState
        The state, advanced in place (its nominal frequencies must be set).
    rate : float or ndarray (...)
        The INS rate, rad/s (the tracker high-passes it).
    w_hat, lock, snr : ndarray (..., 3)
        The sub-band estimator's frequencies (rad/s), lock flags and band SNR (dB).

    Returns
    -------
    (omega_track, acquired) : ndarray (..., 3)
        The tracked frequency (rad/s; the sub-band omega_hat where not acquired) and
        whether each mode has been acquired (a first lock was taken).
    """
    d = st.design
    dt = st.dt
    x = highpass_step(st.hp, st.h, rate)
    nominal = st.nominal
    ratio = st.ratio
    never = np.isnan(ratio)
    first = None  # no first lock this tick (the common case: no mask arithmetic)
    if st.buf.shape[-1]:
        _record(st, x)
        retry = st.retry
        st.retry = np.maximum(retry - dt, 0.0)
        # first-lock decisions only on a fixed grid of the record (every refine_every_s):
        # they then do not depend on the tick an estimate arrived at
        if st.bi % max(1, int(round(d.refine_every_s / dt))) == 0:
            first = lock & never & (retry <= 0.5 * dt)
    else:
        first = lock & never
    if first is not None and not first.any():
        first = None
    meas = w_hat / nominal
    if first is not None and st.buf.shape[-1]:
        w_ref, line = refine_first_lock(st, w_hat, first)
        st.retry = np.where(first & ~line, d.refine_retry_s, st.retry)
        first = first & line
        meas = np.where(first, w_ref / nominal, meas)
        if not first.any():
            first = None
    good = lock & (snr >= d.snr_gate_db)
    if first is not None:
        good &= ~first
    k = dt / d.ratio_tau_s if d.ratio_tau_s > 0 else 1.0
    fll_on = d.fll_bandwidth_ratio > 0.0
    if fll_on:
        kf = dt / d.fll_tau_s
        listening = ~never & (st.fll_wait <= 0.0)
        fr = st.fr
        # arg R (np.angle's own arctan2) and the clip as min(max()): the same numbers,
        # fewer dispatches on these small arrays
        step = np.where(listening, kf * (np.arctan2(fr.imag, fr.real) / dt) / nominal, 0.0)
        held = np.minimum(np.maximum(ratio + step, 1.0 - d.ratio_limit), 1.0 + d.ratio_limit)
    else:
        held = ratio
    ratio = np.where(good, ratio + k * (meas - ratio), held)
    fll_wait = np.maximum(st.fll_wait - dt, 0.0)
    if first is not None:
        ratio = np.where(first, meas, ratio)
        # the demodulation jumps to the first-lock frequency: the discriminator restarts
        # empty and is not listened to until it has settled
        fll_wait = np.where(first, d.fll_holdoff_s + d.fll_avg_s, fll_wait)
    acquired = ~np.isnan(ratio)
    st.fll_wait = fll_wait
    st.ratio = ratio
    omega = np.where(acquired, ratio * nominal, w_hat)
    if fll_on:
        st.phi, _, v = demodulate(st.phi, omega, dt, x)
        # narrow discriminator around omega: the baseband rotates at omega_true - omega
        fw = st.fw
        if first is not None:
            fw[:, first] = 0.0
        f0, f1 = fw  # f1: the second stage's last output w[k-1]
        af = 1.0 - np.exp(-d.fll_bandwidth_ratio * omega * dt)
        f0 += af * (v - f0)
        w2 = f1 + af * (f0 - f1)
        ka = dt / d.fll_avg_s
        st.fr = np.where(acquired & (fll_wait <= d.fll_avg_s),
                         st.fr + ka * (w2 * f1.conj() - st.fr), 0.0)
        f1[...] = w2
    return omega, acquired


def _record(st: TrackerState, x: Any) -> None:
    """Append the high-passed rate ``x`` to the ring the first-lock periodogram reads."""
    n = st.buf.shape[-1]
    st.buf[..., st.bi % n] = x
    st.bi += 1
