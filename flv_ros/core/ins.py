"""INS model, Eq. (3): the INS sees the rigid motion minus the local elastic rotation.

Per plane::

    q_T     = q_r     - sum_j sigma_j g_j'  + b + n_q        (rad/s)
    theta_T = theta_r - sum_j sigma_j g_j   + n_theta        (rad)

with white noise n (seeded, reproducible), a constant rate bias b, quantization of the
rate to a step Q (round to nearest) and a latency of L samples (the sample published at
tick k was taken at tick k - L; the first L ticks repeat the first sample).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from flv_ros.core import faults as fault_schedule
from flv_ros.core.plant import PlantTruth
from flv_ros.core.scenario import SensorSpec

NOISE_BLOCK = 1024  # noise is drawn in blocks; the sequence does not depend on the block


@dataclass(frozen=True)
class InsSample:
    """One INS sample: ``rate`` (q_T, r_T) in rad/s, ``angle`` (theta_T, psi_T) in rad.

    ``t`` is the scenario time (s) at which the sample was taken, ``k`` its tick.
    """

    k: int
    t: float
    rate: np.ndarray
    angle: np.ndarray


def bending_rate(truth: PlantTruth) -> np.ndarray:
    """q_b = sum_j sigma_j g_j' per plane (rad/s)."""
    return (truth.sigma * truth.g_dot).sum(axis=1)


def bending_angle(truth: PlantTruth) -> np.ndarray:
    """theta_b = sum_j sigma_j g_j per plane (rad)."""
    return (truth.sigma * truth.g).sum(axis=1)


class Ins:
    """Inertial navigation system model (see module docstring).

    Parameters
    ----------
    sensor:
        Noise, bias, quantization and latency.
    seed:
        Seed of the noise generator.
    """

    def __init__(self, sensor: SensorSpec, *, seed: int, faults: tuple = ()):
        self.sensor = sensor
        self._faults = tuple(f for f in faults if f.kind.startswith("ins_"))
        self._burst_rng = np.random.default_rng([seed, 4])
        self._last: InsSample | None = None
        self._rng = np.random.default_rng([seed, 2])
        self._noise = np.zeros((0, 4))
        self._i = 0
        self._queue: deque[InsSample] = deque()

    def _next_noise(self) -> np.ndarray:
        if self._i >= self._noise.shape[0]:
            self._noise = self._rng.standard_normal((NOISE_BLOCK, 4))
            self._i = 0
        n = self._noise[self._i]
        self._i += 1
        return n

    def ideal(self, truth: PlantTruth) -> InsSample:
        """Noise-free Eq. (3) mixing."""
        return InsSample(
            k=truth.k,
            t=truth.t,
            rate=truth.q_r - bending_rate(truth),
            angle=truth.theta_r - bending_angle(truth),
        )

    def measure(self, truth: PlantTruth) -> InsSample | None:
        """The sample published at this tick (noise, bias, quantization, latency).

        With INS faults scheduled (:mod:`flv_ros.core.faults`): ``None`` during a dropout,
        non-finite values, the previous sample repeated (stuck), or extra noise.
        """
        s = self.sensor
        n = self._next_noise()
        rate = truth.q_r - bending_rate(truth) + (s.rate_bias_rad_s + s.rate_noise_rad_s * n[0:2])
        angle = truth.theta_r - bending_angle(truth) + s.angle_noise_rad * n[2:4]
        if self._faults:
            return self._faulty(truth, rate, angle)
        if s.quantization_rad_s > 0.0:
            rate = np.round(rate / s.quantization_rad_s) * s.quantization_rad_s
        return self._delayed(InsSample(k=truth.k, t=truth.t, rate=rate, angle=angle))

    def _delayed(self, sample: InsSample) -> InsSample:
        self._queue.append(sample)
        while len(self._queue) > self.sensor.latency_samples + 1:
            self._queue.popleft()
        return self._queue[0]

    def _faulty(self, truth: PlantTruth, rate: np.ndarray, angle: np.ndarray) -> InsSample | None:
        t = truth.t
        for f in fault_schedule.active(self._faults, "ins_noise_burst", t):
            rate = rate + f.rate_noise_rad_s * self._burst_rng.standard_normal(2)
        if self.sensor.quantization_rad_s > 0.0:
            q = self.sensor.quantization_rad_s
            rate = np.round(rate / q) * q
        sample = self._delayed(InsSample(k=truth.k, t=t, rate=rate, angle=angle))
        if fault_schedule.active(self._faults, "ins_stuck", t) and self._last is not None:
            return self._last
        nonfinite = fault_schedule.active(self._faults, "ins_nonfinite", t)
        if nonfinite:
            bad = np.full(2, nonfinite[0].value)
            sample = InsSample(k=sample.k, t=sample.t, rate=bad, angle=bad.copy())
        if fault_schedule.active(self._faults, "ins_dropout", t):
            return None
        self._last = sample
        return sample
