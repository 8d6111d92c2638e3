r"""Vectorised kernels of the batched loop's components, each with its typed state.

The scalar loop's components (:mod:`flv_ros.core.closed_loop`) over a leading batch axis
(run r, control mode m, plane p); each kernel is the scalar one's arithmetic, term for
term, so a run equals its scalar run to rounding (vectorized libm, summation order):

* :class:`NoiseBlocks` -- the scalar loop's generators (buffet ``[seed, 1]``, INS
  ``[seed, 2]``, turbulence ``[seed, 3]``) drawn in blocks of ``NOISE_BLOCK`` ticks (a
  block of shape (n, k) is the same stream as n draws of k);
* :class:`InsKernel` -- the INS of :mod:`flv_ros.core.ins`: q_T = q_r - sum_j sigma_j g_j',
  theta_T = theta_r - sum_j sigma_j g_j, plus bias, white noise and quantisation
  (round half to even) of the rate;
* :class:`WindKernel` -- first-order turbulence w+ = a w + s sqrt(1 - a^2) n,
  a = exp(-dt / tau), plus the 1 - cos gusts of the scenario;
* :class:`NotchKernel` -- three DF-II transposed notches in series on q_T and theta_T
  (:mod:`flv_ros.core.notch`), coefficients from :func:`flv_ros.core.filters.notch_coefficients`;
* :class:`AdaptiveCentresKernel` -- the adaptive notch's centres: omega_hat while locked,
  else the held ratio times the nominal schedule, the nominal before a first lock;
* :class:`ProposedKernel` -- the estimator's frequency tracker
  (:func:`flv_ros.core.subband.tracker.track_tick` on a
  :class:`~flv_ros.core.subband.tracker.TrackerState`) and the proposed control
  (:class:`~flv_ros.core.vibration.planes.ProposedPlanes`, the controller's own two-plane
  kernel), with leading axes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from flv_ros.core.filters import Biquad
from flv_ros.core.metrics import plant_rate
from flv_ros.core.noise import NOISE_BLOCK
from flv_ros.core.scenario import Scenario
from flv_ros.core.subband.tracker import TrackerDesign, TrackerState, track_tick
from flv_ros.core.vibration import ProposedDesign, ProposedState
from flv_ros.core.vibration.planes import ProposedPlanes


@dataclass
class NoiseBlocks:
    """Per-run generators and the current block of their draws (module docstring)."""

    seeds: Sequence[int]
    modal_excitation: np.ndarray  # (R, 6) buffet force RMS per plane and mode
    rng_buf: list = field(init=False)
    rng_ins: list = field(init=False)
    rng_turb: list = field(init=False)
    ins: np.ndarray | None = None  # (BLOCK, R, 4)
    turb: np.ndarray | None = None  # (BLOCK, R, 2)
    buffet: np.ndarray | None = None  # (BLOCK, R, 6)

    def __post_init__(self) -> None:
        self.rng_buf = [np.random.default_rng([s, 1]) for s in self.seeds]
        self.rng_ins = [np.random.default_rng([s, 2]) for s in self.seeds]
        self.rng_turb = [np.random.default_rng([s, 3]) for s in self.seeds]

    def at(self, k: int) -> int:
        """Index of tick ``k`` in the current blocks (drawing the next blocks when due)."""
        bi = k % NOISE_BLOCK
        if bi == 0:
            self.ins = np.stack([g.standard_normal((NOISE_BLOCK, 4)) for g in self.rng_ins],
                                axis=1)
            self.turb = np.stack([g.standard_normal((NOISE_BLOCK, 2)) for g in self.rng_turb],
                                 axis=1)
            buf = np.stack([g.standard_normal((NOISE_BLOCK, 6)) for g in self.rng_buf], axis=1)
            self.buffet = buf * self.modal_excitation[None]
        return bi


@dataclass(frozen=True)
class InsKernel:
    """Per-run INS parameters, arrays (R, 1, 1) (noise RMS, bias) and (R,) (quantum)."""

    rate_noise: np.ndarray
    angle_noise: np.ndarray
    bias: np.ndarray
    quantum: np.ndarray

    @staticmethod
    def of(scenarios: Sequence[Scenario]) -> InsKernel:
        col = lambda f: np.array([f(sc.sensor) for sc in scenarios])  # noqa: E731
        return InsKernel(col(lambda s: s.rate_noise_rad_s)[:, None, None],
                         col(lambda s: s.angle_noise_rad)[:, None, None],
                         col(lambda s: s.rate_bias_rad_s)[:, None, None],
                         col(lambda s: s.quantization_rad_s))

    def measure(self, x: np.ndarray, sigma: np.ndarray, nz: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_T truth, measured rate, measured angle) of the states ``x`` (R, M, 2, 11),
        modal slopes ``sigma`` (R, 2, 3) and the tick's INS draws ``nz`` (R, 4)."""
        g_dot = x[..., 6:9]
        gg = x[..., 3:6]
        sg = sigma[:, None]
        qb = ((sg[..., 0] * g_dot[..., 0] + sg[..., 1] * g_dot[..., 1])
              + sg[..., 2] * g_dot[..., 2])
        thb = ((sg[..., 0] * gg[..., 0] + sg[..., 1] * gg[..., 1]) + sg[..., 2] * gg[..., 2])
        nz = nz[:, None, :]  # (R, 1, 4)
        q_t = plant_rate(x[..., 1], qb)
        y_rate = q_t + (self.bias + self.rate_noise * nz[..., 0:2])
        y_angle = x[..., 2] - thb + self.angle_noise * nz[..., 2:4]
        if np.any(self.quantum > 0):
            qq = self.quantum[:, None, None]
            y_rate = np.where(qq > 0, np.round(y_rate / np.where(qq > 0, qq, 1.0)) * qq, y_rate)
        return q_t, y_rate, y_angle


@dataclass
class WindKernel:
    """Turbulence state (R, 2) and the scenario's gusts (module docstring)."""

    scenario: Scenario
    level: np.ndarray  # (R,) turbulence RMS, rad
    dt: float
    turb: np.ndarray = field(init=False)  # (R, 2) turbulence wind angle, rad
    decay: float = field(init=False)
    gain: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.turb = np.zeros((self.level.shape[0], 2))
        self.decay = math.exp(-self.dt / self.scenario.turbulence_tau_s)
        self.gain = self.level * math.sqrt(1.0 - self.decay**2)

    def wind(self, k: int) -> np.ndarray:
        """Wind angle (R, 2) held over tick ``k``: turbulence plus gusts."""
        wind = self.turb.copy()
        for gust in self.scenario.gusts:
            tau = k * self.dt - gust.start_s
            if 0.0 <= tau <= gust.duration_s:
                p = 0 if gust.plane == "pitch" else 1
                wind[:, p] += 0.5 * gust.amplitude_rad * (1.0 - math.cos(
                    2.0 * math.pi * tau / gust.duration_s))
        return wind

    def advance(self, draws: np.ndarray) -> None:
        """Turbulence of the next tick from the tick's draws (R, 2)."""
        if np.any(self.level > 0.0):
            tb = self.gain[:, None] * draws
            self.turb = np.where(self.level[:, None] > 0.0, self.decay * self.turb + tb,
                                 self.turb)


@dataclass
class NotchKernel:
    """State (R, plane, signal, mode, 2) of the notch cascades on q_T and theta_T."""

    lead: tuple[int, int]  # (R, planes)
    state: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.state = np.zeros(self.lead + (2, 3, 2))

    def step(self, coef: Biquad, rate: np.ndarray, angle: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
        """Filtered (rate, angle) (R, planes); ``coef`` arrays broadcast to (R, planes, 3)."""
        stt = self.state
        out = []
        for sgi, x in enumerate((rate, angle)):
            for j in range(3):
                b0, b1, b2, a1, a2 = (c[..., j] for c in coef)
                s0 = stt[:, :, sgi, j, 0]
                s1 = stt[:, :, sgi, j, 1]
                y = b0 * x + s0
                stt[:, :, sgi, j, 0] = b1 * x - a1 * y + s1
                stt[:, :, sgi, j, 1] = b2 * x - a2 * y
                x = y
            out.append(x)
        return out[0], out[1]


@dataclass
class AdaptiveCentresKernel:
    """Held ratio omega_hat / nominal at the last lock, (R, planes, 3) (nan: never)."""

    lead: tuple[int, int]
    held: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.held = np.full(self.lead + (3,), np.nan)

    def centres(self, nominal: np.ndarray, w_hat: np.ndarray, lock: np.ndarray) -> np.ndarray:
        """Notch centres (rad/s) from the estimate and the nominal schedule."""
        self.held = np.where(lock, w_hat / nominal, self.held)
        return np.where(lock, w_hat, np.where(np.isnan(self.held), nominal,
                                              self.held * nominal))


@dataclass
class ProposedKernel:
    """The tracker's state and the proposed control over (R, planes)."""

    design: ProposedDesign
    tracker_design: TrackerDesign
    dt: float
    omega_c: float
    lead: tuple[int, int]
    tracker: TrackerState = field(init=False)
    control: ProposedPlanes = field(init=False)

    def __post_init__(self) -> None:
        self.tracker = TrackerState(self.tracker_design, self.dt, lead=self.lead)
        self.control = ProposedPlanes(self.design, self.dt, self.omega_c, self.lead)

    @property
    def state(self) -> ProposedState:
        """The control's state."""
        return self.control.state

    def step(self, rate: np.ndarray, w_hat: np.ndarray, lock: np.ndarray, snr: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(vibration command, dK_theta, dK_q) answering the INS rate (R, planes), given
        the sub-band estimate (w_hat, lock, snr) (R, planes, 3)."""
        omega, acquired = track_tick(self.tracker, rate, w_hat, lock, snr)
        return self.control.step(rate, omega, acquired, lock)
