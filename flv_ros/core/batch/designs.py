r"""Batched kernels of the baseline designs ``oracle``, ``classical`` and ``robust``.

Each is its scalar control (:mod:`flv_ros.core.controller`, :mod:`flv_ros.core.designs`)
over a leading batch axis (run r, plane p, signal s), term for term:

* :class:`LinearFilterKernel` -- the discrete SISO filter of
  :class:`~flv_ros.core.designs.classical.StreamingFilter` on every (run, plane, signal)::

      y[k] = C x[k] + D u[k],    x[k+1] = A x[k] + B u[k]

  with per-plane matrices (A (P, n, n) ...): the classical design's Tustin filter
  (:meth:`~flv_ros.core.designs.classical.ClassicalDesign.discrete`) or a robust table
  entry's K_inf F;
* :class:`ClassicalKernel` -- the fixed filter F on q_T and theta_T, and the rigid-gain
  correction dK = K(G F) - K(G) of :func:`~flv_ros.core.designs.classical.resolved_gains`
  at each schedule refresh (the controller's nominal model);
* :class:`RobustKernel` -- the blend (1 - lambda) u_i + lambda u_{i+1} of the two
  adjacent K_inf F of :class:`~flv_ros.core.designs.robust.BlendedController` (the next
  one keeps running when the bracket moves on) on q_T and on the attitude error
  theta_c - theta_T; its rigid gains are the classical re-solve;
* ``oracle`` is the proposed kernel (:class:`~flv_ros.core.batch.kernels.ProposedKernel`)
  with :data:`~flv_ros.core.designs.oracle.ORACLE_DESIGN`, fed :func:`oracle_estimate`:
  each run's plant frequencies (the dispersed plant's omega_j at the last refresh),
  locked, band SNR infinite.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from flv_ros.core.autopilot import AutopilotGains
from flv_ros.core.designs.classical import classical_design, gain_corrections
from flv_ros.core.designs.robust import bracket, next_pair, robust_table
from flv_ros.core.vehicle import PLANES, Vehicle, VehicleState


class LinearFilterKernel:
    """State x (R, P, S, n) of the filter (module docstring); matrices per plane."""

    def __init__(self, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
                 lead: tuple[int, int, int]):
        self.A = np.asarray(A, dtype=float)  # (P, n, n)
        self.B = np.asarray(B, dtype=float).reshape(self.A.shape[:2])  # (P, n)
        self.C = np.asarray(C, dtype=float).reshape(self.A.shape[:2])  # (P, n)
        self.D = np.asarray(D, dtype=float).reshape(self.A.shape[0])  # (P,)
        self.x = np.zeros(lead + (self.A.shape[-1],))

    @staticmethod
    def of(entries: Sequence[tuple], lead: tuple[int, int, int]) -> LinearFilterKernel:
        """The kernel of one (A, B, C, D) per plane."""
        return LinearFilterKernel(*(np.stack([np.asarray(e[i], dtype=float) for e in entries])
                                    for i in range(4)), lead)

    def step(self, u: np.ndarray) -> np.ndarray:
        """Output (R, P, S) for the inputs ``u`` (R, P, S); advances the state."""
        x = self.x
        # matmul (not a sum over the last axis): the same dot product as the scalar C @ x
        y = (np.matmul(self.C[None, :, None, None, :], x[..., None])[..., 0, 0]
             + self.D[None, :, None] * u)
        self.x = (np.matmul(self.A[None, :, None], x[..., None])[..., 0]
                  + self.B[None, :, None, :] * u[..., None])
        return y


class ClassicalKernel:
    """The classical design's filter state and its rigid-gain correction (module
    docstring), for R runs and both planes."""

    def __init__(self, model: Vehicle, rate_hz: float, runs: int):
        self.model = model
        self.design = classical_design(model, rate_hz=rate_hz)
        abcd = self.design.discrete(1.0 / rate_hz)
        self.filter = LinearFilterKernel.of([abcd, abcd], (runs, len(PLANES), 2))
        self.dk_theta = np.zeros(len(PLANES))
        self.dk_q = np.zeros(len(PLANES))

    def update_model(self, state: VehicleState, gains: Sequence[AutopilotGains]) -> None:
        """dK per plane at a schedule refresh (``ClassicalControl.update_model``)."""
        for p, (dk_theta, dk_q) in enumerate(gain_corrections(state, gains, self.design,
                                                              self.model)):
            self.dk_theta[p], self.dk_q[p] = dk_theta, dk_q

    def feedback(self, rate: np.ndarray, angle: np.ndarray, theta_c: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Filtered (rate, angle) (R, P)."""
        y = self.filter.step(np.stack([rate, angle], axis=-1))
        return y[..., 0], y[..., 1]


class RobustKernel(ClassicalKernel):
    """The blended K_inf F pair on (rate, attitude error), and the classical dK."""

    def __init__(self, model: Vehicle, rate_hz: float, runs: int):
        super().__init__(model, rate_hz, runs)
        self.tables = [robust_table(model, name, rate_hz=rate_hz) for name in PLANES]
        self.lead = (runs, len(PLANES), 2)
        self.i = -1
        self.lam = 0.0
        self.pair: list[LinearFilterKernel] = []

    def _filter(self, j: int) -> LinearFilterKernel:
        return LinearFilterKernel.of([(e[j]["A"], e[j]["B"], e[j]["C"], e[j]["D"])
                                      for e in self.tables], self.lead)

    def update_model(self, state: VehicleState, gains: Sequence[AutopilotGains]) -> None:
        """The classical dK, and the bracket of the flight time (``BlendedController``)."""
        super().update_model(state, gains)
        i, self.lam = bracket(self.model.times, state.t)
        if i != self.i:
            self.pair, self.i = next_pair(self.pair, self.i, i, self._filter), i

    def feedback(self, rate: np.ndarray, angle: np.ndarray, theta_c: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """(K_inf F q_T, theta_c - K_inf F (theta_c - theta_T)) (R, P) of the blend."""
        u = np.stack([rate, theta_c - angle], axis=-1)
        a, b = self.pair
        y = (1.0 - self.lam) * a.step(u) + self.lam * b.step(u)
        return y[..., 0], theta_c - y[..., 1]


def oracle_estimate(plant_omega: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(omega_hat, lock, snr_db) (R, P, 3) of the oracle: the plant's true frequencies."""
    return plant_omega, np.ones(plant_omega.shape, dtype=bool), np.full(plant_omega.shape,
                                                                         np.inf)
