r"""The proposed control over an axis of planes: the high-pass and :func:`proposed_tick`.

One kernel serves the controller (lead ``(2,)``: pitch and yaw in one call) and the
Monte Carlo (lead ``(runs, planes)``, behind the tracker:
:class:`flv_ros.core.batch.kernels.ProposedKernel`).  Per plane it is the arithmetic of
:class:`~flv_ros.core.vibration.runtime.ProposedPlane`, elementwise, so a plane of the
kernel equals that plane run alone bit for bit, with half (or 1/R) of the array
operations per plane and tick.  The rigid-body high-pass on the INS rate q is the
plane's 2nd-order Butterworth (:func:`flv_ros.core.subband.tracker.highpass_step`)::

    x = b0 q + h1,   h1 <- b1 q - a1 x + h2,   h2 <- b2 q - a2 x
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flv_ros.core.filters import Biquad, butter_highpass2
from flv_ros.core.subband.tracker import highpass_step
from flv_ros.core.vibration.design import ProposedDesign
from flv_ros.core.vibration.runtime import ProposedState, proposed_tick


@dataclass
class ProposedPlanes:
    """High-pass state (2, *lead) and the proposed control's state over ``lead``."""

    design: ProposedDesign
    dt: float
    omega_c: float
    lead: tuple[int, ...]
    hp: Biquad = field(init=False)
    h: np.ndarray = field(init=False)
    state: ProposedState = field(init=False)

    def __post_init__(self) -> None:
        self.hp = butter_highpass2(self.design.highpass_rad_s, self.dt)
        self.h = np.zeros((2,) + tuple(self.lead))
        self.state = ProposedState(self.design, self.dt, self.omega_c, lead=tuple(self.lead))

    def step(self, rate: np.ndarray, omega: np.ndarray, acquired: np.ndarray,
             lock: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(vibration command (rad), dK_theta, dK_q), each of shape ``lead``, answering
        the INS rate ``rate`` (rad/s, shape ``lead``) at the estimator's tracked
        frequencies ``omega`` (rad/s), with its acquired and lock flags (``lead`` + (3,))."""
        x = highpass_step(self.hp, self.h, rate)
        total, dk_theta, dk_q, _ = proposed_tick(self.state, x, omega, acquired, lock)
        return total, dk_theta, dk_q

    def skip(self, rate: np.ndarray) -> None:
        """A tick without an estimate: only the high-pass runs on."""
        highpass_step(self.hp, self.h, rate)
