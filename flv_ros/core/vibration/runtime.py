r"""Streaming proposed vibration control: lock, hold, the frequency in use, one tick.

The law and its gains are in :mod:`flv_ros.core.vibration.design` and
:mod:`flv_ros.core.vibration.gains`; this module runs them tick by tick on arrays
(..., 3): one plane (:class:`ProposedPlane`) or a batch of planes (the same
:func:`proposed_tick` on a :class:`ProposedState` with leading axes).

Lock interplay: a mode without lock contributes nothing.  The fade factor alpha_j ramps to
1 in ``fade_s`` while the estimator holds lock, is held for ``hold_s`` after a loss of
lock, then ramps to 0 in ``fade_s``.  Once the control suppresses a mode its content in
q_T drops toward the noise floor and the estimator's band SNR falls under its lock-off
threshold; switching the damping off then would let a destabilised mode regrow and
limit-cycle in and out of lock.  While unlocked the estimate is held as the ratio
r_j = omega_hat_j / omega_nom_j(t_lock) to the model's frequency schedule and propagated,
omega_j = r_j omega_nom_j(t), so the held value follows the burn instead of going stale.

Frequency used (why a frequency-locked loop).  At low band SNR the estimator's locked
estimate is biased by the tilted floor of the wide band, and once the mode is suppressed
its SNR stays low, so an "acquire at high SNR only" rule never re-acquires.  The
controller therefore measures the residual frequency itself on its own demodulator:
v = x e^{-j phi} is passed through two narrow one-pole stages (bandwidth
b_f = ``fll_bandwidth_ratio`` omega), the lag-1 product w[k] conj(w[k-1]) is averaged over
``fll_avg_s`` and its angle / dt is the offset omega_true - omega of the dominant residual
within +-b_f; the held ratio integrates it::

    r <- r + (dt / fll_tau_s) (arg <w[k] w*[k-1]>) / (dt omega_nom)      (after first lock)

The fixed point is the centroid of the closed-loop residual inside the narrow window,
i.e. the damped closed-loop mode (with the wide band-pass itself as the discriminator the
centroid is dominated by the floor).  After the first lock (taken from the controller's
own record, :mod:`flv_ros.core.vibration.first_lock`) estimator samples move the ratio
(time constant ``ratio_tau_s``) only when locked with band SNR >= ``snr_gate_db``.

Everything is a deterministic function of the INS samples and the EstimatorOutput fields.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flv_ros.core.autopilot import AutopilotGains
from flv_ros.core.filters import butter_highpass2
from flv_ros.core.vehicle import DEFAULT_CROSSOVER_RAD_S, PlaneModel, Servo
from flv_ros.core.vibration.design import DEFAULT_DESIGN, N_MODES, ProposedDesign
from flv_ros.core.vibration.first_lock import refine_buffer_len, refine_first_lock
from flv_ros.core.vibration.gains import GainCache, ModelArrays, cached_gains, gain_stages


@dataclass
class ProposedState:
    """State of the proposed control over planes of leading shape ``lead`` (arrays (..., 3)).

    ``servo``, ``ma`` (the model and rigid gains) and ``nominal`` (the model's modal
    frequencies, rad/s) are set by a model update; ``cache`` None forces a re-solve.
    """

    design: ProposedDesign
    dt: float
    omega_c: float
    lead: tuple[int, ...] = ()
    servo: Servo | None = None
    ma: ModelArrays | None = None
    nominal: np.ndarray | None = None
    cache: GainCache | None = None
    y: np.ndarray = field(init=False)  # (n, ..., 3) the low-pass stages, baseband
    phi: np.ndarray = field(init=False)  # demodulation phase, rad
    alpha: np.ndarray = field(init=False)  # fade factor
    hold: np.ndarray = field(init=False)  # hold time left after a loss of lock, s
    ratio: np.ndarray = field(init=False)  # omega_hat / nominal (nan: never locked)
    fw: np.ndarray = field(init=False)  # FLL: 2 narrow stages, previous output
    fr: np.ndarray = field(init=False)  # FLL: averaged lag-1 product
    buf: np.ndarray = field(init=False)  # ring of the high-passed rate (first lock)
    bi: int = field(init=False)  # samples written to the ring so far
    retry: np.ndarray = field(init=False)  # wait before the next first-lock attempt, s
    fll_wait: np.ndarray = field(init=False)  # FLL hold-off left after the first lock, s
    omega_used: np.ndarray = field(init=False)  # frequency demodulated at, rad/s

    def __post_init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Back to the state before the first tick (the model is kept)."""
        sh = tuple(self.lead) + (N_MODES,)
        self.y = np.zeros((self.design.lp_order,) + sh, dtype=complex)
        self.phi = np.zeros(sh)
        self.alpha = np.zeros(sh)
        self.hold = np.zeros(sh)
        self.ratio = np.full(sh, np.nan)
        self.fw = np.zeros((3,) + sh, dtype=complex)
        self.fr = np.zeros(sh, dtype=complex)
        self.buf = np.zeros(tuple(self.lead) + (refine_buffer_len(self.design, self.dt),))
        self.bi = 0
        self.retry = np.zeros(sh)
        self.fll_wait = np.zeros(sh)
        self.cache = None
        self.omega_used = np.full(sh, np.nan)

    def set_model(self, servo: Servo, ma: ModelArrays, nominal: np.ndarray) -> None:
        """New model (servo, model arrays, modal frequencies): the gains are re-solved."""
        self.servo, self.ma, self.nominal = servo, ma, nominal
        self.cache = None


class ProposedPlane:
    """Streaming proposed vibration control of one plane (module docstring)."""

    def __init__(self, rate_hz: float, design: ProposedDesign = DEFAULT_DESIGN,
                 crossover_rad_s: float = DEFAULT_CROSSOVER_RAD_S):
        self.omega_c = float(crossover_rad_s)
        self.dt = 1.0 / rate_hz
        self.design = design
        self.hp = butter_highpass2(design.highpass_rad_s, self.dt)
        self.model: PlaneModel | None = None
        self.servo: Servo | None = None
        self.gains: AutopilotGains | None = None
        self.state = ProposedState(design, self.dt, self.omega_c)
        self.reset()

    def reset(self) -> None:
        """Back to the state before the first tick (the model is kept)."""
        self._h1 = 0.0
        self._h2 = 0.0
        self.state.reset()
        self.last_components = [0.0] * N_MODES
        self.gain_correction = (0.0, 0.0)

    @property
    def omega_used(self) -> np.ndarray:
        """Frequencies (rad/s) the components demodulate at (nan before a first lock)."""
        return self.state.omega_used

    def update_model(self, model: PlaneModel, servo: Servo, gains: AutopilotGains) -> None:
        """New frozen-time model, servo and rigid gains of this plane."""
        self.model, self.servo, self.gains = model, servo, gains
        self.state.set_model(servo, ModelArrays.one(model, gains),
                             np.asarray(model.omega, dtype=float))

    def step(self, rate: float, estimate: Any | None) -> float:
        """Vibration-cancelling component (rad) answering the INS rate ``rate`` (rad/s)."""
        b0, b1, b2, a1, a2 = self.hp
        x = b0 * rate + self._h1
        self._h1 = b1 * rate - a1 * x + self._h2
        self._h2 = b2 * rate - a2 * x
        if estimate is None or self.model is None:
            record_rate(self.state, x)  # the record runs on every tick, estimate or not
            self.last_components = [0.0] * N_MODES
            self.gain_correction = (0.0, 0.0)
            return 0.0
        snr = getattr(estimate, "snr_db", None)  # absent: every locked sample passes the gate
        snr = np.full(N_MODES, np.inf) if snr is None else np.asarray(snr, dtype=float)
        total, dkt, dkq, comps = proposed_tick(
            self.state, x, np.asarray(estimate.omega_hat, float),
            np.asarray(estimate.lock, bool), snr)
        self.last_components = [float(v) for v in comps]
        self.gain_correction = (float(dkt), float(dkq))
        return float(total)


def proposed_tick(st: ProposedState, x: np.ndarray | float, w_hat: np.ndarray,
                  lock: np.ndarray, snr: np.ndarray
                  ) -> tuple[Any, Any, Any, np.ndarray]:
    """One tick of the proposed control on arrays (..., 3) (one plane or a batch).

    Parameters
    ----------
    st : ProposedState
        The state, advanced in place (its model must be set).
    x : float or ndarray (...)
        The high-passed INS rate, rad/s.
    w_hat, lock, snr : ndarray (..., 3)
        The estimator's frequencies (rad/s), lock flags and band SNR (dB).

    Returns
    -------
    (total, dK_theta, dK_q, components)
        The vibration command (rad), the rigid-gain correction and the per-mode
        components u_j (..., 3).
    """
    d = st.design
    dt = st.dt
    step_alpha = dt / d.fade_s if d.fade_s > 0 else 1.0
    nominal = st.nominal
    ratio = st.ratio
    meas = w_hat / nominal
    first = lock & np.isnan(ratio)
    if st.buf.shape[-1]:
        record_rate(st, x)
        # first-lock decisions only on a fixed grid of the record (every refine_every_s):
        # they then do not depend on the tick an estimate arrived at (a real-time
        # controller holds the estimate one tick older than in lockstep)
        grid = max(1, int(round(d.refine_every_s / dt)))
        first = first & (st.retry <= 0.5 * dt) & (st.bi % grid == 0)
        st.retry = np.maximum(st.retry - dt, 0.0)
        if np.any(first):
            w_ref, line = refine_first_lock(st, w_hat, first)
            st.retry = np.where(first & ~line, d.refine_retry_s, st.retry)
            first = first & line
            meas = np.where(first, w_ref / nominal, meas)
    good = lock & (snr >= d.snr_gate_db) & ~first
    k = dt / d.ratio_tau_s if d.ratio_tau_s > 0 else 1.0
    fll_on = d.fll_bandwidth_ratio > 0.0
    if fll_on:
        kf = dt / d.fll_tau_s
        listening = (st.alpha > 0.0) & (st.fll_wait <= 0.0)
        step = np.where(listening, kf * (np.angle(st.fr) / dt) / nominal, 0.0)
        held = np.clip(ratio + step, 1.0 - d.ratio_limit, 1.0 + d.ratio_limit)
    else:
        held = ratio
    ratio = np.where(first, meas, np.where(good, ratio + k * (meas - ratio), held))
    acquired = ~np.isnan(ratio)
    # the demodulation jumps to the first-lock frequency and the component fades in:
    # the discriminator restarts empty and is not listened to until both have settled
    fll_wait = np.where(first, d.fll_holdoff_s + d.fll_avg_s, np.maximum(st.fll_wait - dt, 0.0))
    st.fll_wait = fll_wait
    hold = np.where(lock, d.hold_s, np.where(st.hold > 0.0, st.hold - dt, st.hold))
    alpha = np.where(lock | (acquired & (st.hold > 0.0)),
                     np.minimum(1.0, st.alpha + step_alpha),
                     np.maximum(0.0, st.alpha - step_alpha))
    alpha = np.where(acquired, alpha, 0.0)
    omega = np.where(acquired, ratio * nominal, w_hat)
    st.ratio, st.alpha, st.hold = ratio, alpha, hold
    st.cache, c, a, leak = cached_gains(st.cache, st.ma, st.servo, omega, acquired, dt, d,
                                        st.omega_c)
    lt = alpha * leak
    leak_total = ((0j + lt[..., 0]) + lt[..., 1]) + lt[..., 2]
    phi = st.phi + omega * dt
    phi = np.where(phi > math.pi, phi - 2.0 * math.pi, phi)
    st.phi = phi
    rot = np.cos(phi) + 1j * np.sin(phi)
    v = np.asarray(x)[..., None] * rot.conj()
    if fll_on:
        # narrow discriminator around omega: the baseband rotates at omega_true - omega
        fw = st.fw
        fw[:, first] = 0.0
        af = 1.0 - np.exp(-d.fll_bandwidth_ratio * omega * dt)
        fw[0] = fw[0] + af * (v - fw[0])
        w2 = fw[1] + af * (fw[0] - fw[1])
        ka = dt / d.fll_avg_s
        st.fr = np.where(acquired & (fll_wait <= d.fll_avg_s),
                         st.fr + ka * (w2 * fw[2].conj() - st.fr), 0.0)
        fw[1] = w2
        fw[2] = w2
    ys = st.y
    for i in range(ys.shape[0]):
        ys[i] = ys[i] + a * (v - ys[i])
        v = ys[i]
    acc = 0j
    for i, s in enumerate(gain_stages(d)):
        acc = acc + c[..., i] * ys[s - 1]
    u = alpha * (2.0 * acc * rot).real
    total = ((0.0 + u[..., 0]) + u[..., 1]) + u[..., 2]
    st.omega_used = omega
    return total, -st.omega_c * leak_total.imag, leak_total.real, u


def record_rate(st: ProposedState, x: np.ndarray | float) -> None:
    """Append the high-passed rate ``x`` to the ring the first-lock refinement reads."""
    n = st.buf.shape[-1]
    if n:
        st.buf[..., st.bi % n] = x
        st.bi += 1
