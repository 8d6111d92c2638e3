r"""Streaming proposed vibration control: lock, hold, one tick at the tracked frequency.

The law and its gains are in :mod:`flv_ros.core.vibration.design` and
:mod:`flv_ros.core.vibration.gains`; this module runs them tick by tick on arrays
(..., 3): one plane (:class:`ProposedPlane`) or a batch of planes (the same
:func:`proposed_tick` on a :class:`ProposedState` with leading axes).

The frequency each component acts at is the estimator's tracked frequency omega_track
(first-lock periodogram, held ratio on the model's schedule, ratio filter, frequency-
locked loop: :mod:`flv_ros.core.subband.tracker`), taken from the estimate with the
estimator's ``acquired`` flag; the control demodulates at it, phi[k] = phi[k-1] +
omega_track dt, u_j = alpha_j 2 Re(sum_i c_ij y_i e^{j phi}) over its low-pass stages.

Lock interplay: a mode not yet acquired contributes nothing.  The fade factor alpha_j
ramps to 1 in ``fade_s`` while the estimator holds lock, is held for ``hold_s`` after a
loss of lock, then ramps to 0 in ``fade_s``.  Once the control suppresses a mode its
content in q_T drops toward the noise floor and the estimator's band SNR falls under its
lock-off threshold; switching the damping off then would let a destabilised mode regrow
and limit-cycle in and out of lock, hence the hold (``hold_s`` = inf by default) while
the tracker keeps omega_track on the burn.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flv_ros.core.autopilot import AutopilotGains
from flv_ros.core.filters import butter_highpass2
from flv_ros.core.subband.tracker import demodulate, highpass_step
from flv_ros.core.vehicle import DEFAULT_CROSSOVER_RAD_S, PlaneModel, Servo
from flv_ros.core.vibration.design import DEFAULT_DESIGN, N_MODES, ProposedDesign
from flv_ros.core.vibration.gains import GainCache, ModelArrays, cached_gains, gain_stages


@dataclass
class ProposedState:
    """State of the proposed control over planes of leading shape ``lead`` (arrays (..., 3)).

    ``servo`` and ``ma`` (the model and rigid gains) are set by a model update; ``cache``
    None forces a re-solve.
    """

    design: ProposedDesign
    dt: float
    omega_c: float
    lead: tuple[int, ...] = ()
    servo: Servo | None = None
    ma: ModelArrays | None = None
    cache: GainCache | None = None
    y: np.ndarray = field(init=False)  # (n, ..., 3) the low-pass stages, baseband
    phi: np.ndarray = field(init=False)  # demodulation phase, rad
    alpha: np.ndarray = field(init=False)  # fade factor
    hold: np.ndarray = field(init=False)  # hold time left after a loss of lock, s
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
        self.cache = None
        self.omega_used = np.full(sh, np.nan)

    def set_model(self, servo: Servo, ma: ModelArrays) -> None:
        """New model (servo, model arrays): the gains are re-solved."""
        self.servo, self.ma = servo, ma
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
        self._h = np.zeros(2)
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
        self.state.set_model(servo, ModelArrays.one(model, gains))

    def step(self, rate: float, estimate: Any | None) -> float:
        """Vibration-cancelling component (rad) answering the INS rate ``rate`` (rad/s),
        at the estimate's tracked frequency (``omega_hat``, ``acquired``, ``lock``)."""
        x = highpass_step(self.hp, self._h, rate)
        if estimate is None or self.model is None:
            self.last_components = [0.0] * N_MODES
            self.gain_correction = (0.0, 0.0)
            return 0.0
        total, dkt, dkq, comps = proposed_tick(
            self.state, x, np.asarray(estimate.omega_hat, float),
            np.asarray(estimate.acquired, bool), np.asarray(estimate.lock, bool))
        self.last_components = [float(v) for v in comps]
        self.gain_correction = (float(dkt), float(dkq))
        return float(total)


def proposed_tick(st: ProposedState, x: np.ndarray | float, omega: np.ndarray,
                  acquired: np.ndarray, lock: np.ndarray
                  ) -> tuple[Any, Any, Any, np.ndarray]:
    """One tick of the proposed control on arrays (..., 3) (one plane or a batch).

    Parameters
    ----------
    st : ProposedState
        The state, advanced in place (its model must be set).
    x : float or ndarray (...)
        The high-passed INS rate, rad/s.
    omega, acquired, lock : ndarray (..., 3)
        The estimator's tracked frequencies (rad/s), acquired flags and lock flags.

    Returns
    -------
    (total, dK_theta, dK_q, components)
        The vibration command (rad), the rigid-gain correction and the per-mode
        components u_j (..., 3).
    """
    d = st.design
    dt = st.dt
    step_alpha = dt / d.fade_s if d.fade_s > 0 else 1.0
    hold = np.where(lock, d.hold_s, np.where(st.hold > 0.0, st.hold - dt, st.hold))
    alpha = np.where(lock | (acquired & (st.hold > 0.0)),
                     np.minimum(1.0, st.alpha + step_alpha),
                     np.maximum(0.0, st.alpha - step_alpha))
    alpha = np.where(acquired, alpha, 0.0)
    st.alpha, st.hold = alpha, hold
    st.cache, c, a, leak = cached_gains(st.cache, st.ma, st.servo, omega, acquired, dt, d,
                                        st.omega_c)
    lt = alpha * leak
    leak_total = ((0j + lt[..., 0]) + lt[..., 1]) + lt[..., 2]
    st.phi, rot, v = demodulate(st.phi, omega, dt, x)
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
