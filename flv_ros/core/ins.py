"""INS model, Eq. (3): the INS sees the rigid motion minus the local elastic rotation.

Per plane::

    q_T     = q_r     - sum_j sigma_j g_j'  + b + n_q        (rad/s)
    theta_T = theta_r - sum_j sigma_j g_j   + n_theta        (rad)

with white noise n (seeded, reproducible), a constant rate bias b, quantization of the
rate to a step Q (round to nearest) and a latency of L samples (the sample published at
tick k was taken at tick k - L; the first L ticks repeat the first sample).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from flv_ros.core import faults as fault_schedule
from flv_ros.core.noise import BlockNormals
from flv_ros.core.plant import I_G, I_GDOT, I_Q, I_THETA, NX, PlantTruth
from flv_ros.core.scenario import SensorSpec

# indices into the plant state (22: pitch block then yaw block) that Eq. (3) reads
_Q0, _Q1 = I_Q, NX + I_Q
_TH0, _TH1 = I_THETA, NX + I_THETA
_G0, _G1 = I_G.start, NX + I_G.start
_GD0, _GD1 = I_GDOT.start, NX + I_GDOT.start


@dataclass(frozen=True, slots=True, init=False)
class InsSample:
    """One INS sample: ``rate`` (q_T, r_T) in rad/s, ``angle`` (theta_T, psi_T) in rad.

    ``t`` is the scenario time (s) at which the sample was taken, ``k`` its tick.
    ``values`` optionally carries (rate0, rate1, angle0, angle1) as Python floats, the
    same numbers as the arrays (the INS model fills it so consumers need not convert);
    read them with :meth:`floats`.
    """

    k: int
    t: float
    rate: np.ndarray
    angle: np.ndarray
    values: tuple[float, float, float, float] | None = field(
        default=None, compare=False, repr=False)

    def __init__(
        self, k: int, t: float, rate: np.ndarray, angle: np.ndarray,
        values: tuple[float, float, float, float] | None = None,
    ):
        # the generated frozen __init__ goes through object.__setattr__ per field; the
        # slot descriptors set the same fields at half the cost (one sample per tick)
        _SET_K(self, k)
        _SET_T(self, t)
        _SET_RATE(self, rate)
        _SET_ANGLE(self, angle)
        _SET_VALUES(self, values)

    def floats(self) -> tuple[float, float, float, float]:
        """(rate0, rate1, angle0, angle1) as Python floats."""
        v = self.values
        if v is None:
            r, a = self.rate, self.angle
            v = (float(r[0]), float(r[1]), float(a[0]), float(a[1]))
        return v


_SET_K, _SET_T, _SET_RATE, _SET_ANGLE, _SET_VALUES = (
    InsSample.__dict__[f].__set__ for f in ("k", "t", "rate", "angle", "values"))


def bending_rate(truth: PlantTruth) -> np.ndarray:
    """q_b = sum_j sigma_j g_j' per plane (rad/s)."""
    return (truth.sigma * truth.g_dot).sum(axis=1)


def _quantize(v: float, q: float) -> float:
    """Round to the nearest multiple of q, ties to even (as numpy.round); NaN, Inf kept."""
    return float(round(v / q)) * q if math.isfinite(v / q) else v / q * q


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
        self._noise = BlockNormals(np.random.default_rng([seed, 2]), 4)
        # the sample published at tick k is the one taken at k - L (the oldest kept)
        self._queue: deque[InsSample] = deque(maxlen=sensor.latency_samples + 1)

    def measure(self, truth: PlantTruth) -> InsSample | None:
        """The sample published at this tick (noise, bias, quantization, latency).

        With INS faults scheduled (:mod:`flv_ros.core.faults`): ``None`` during a dropout,
        non-finite values, the previous sample repeated (stuck), or extra noise.
        """
        x = truth.state.ravel().tolist()
        return self.measure_state(truth.k, truth.t, x, truth.sigma.ravel().tolist())

    def measure_state(
        self, k: int, t: float, x: Sequence[float], sigma: Sequence[float]
    ) -> InsSample | None:
        """:meth:`measure` of the plant state ``x`` (22 floats, the plant's layout) with
        the mode slopes ``sigma`` (6: pitch modes, yaw modes) at tick ``k``, time ``t``.

        The same floating-point operations as :meth:`measure` (which calls it), so the
        offline loop and the INS node, which rebuilds the truth from its message, agree
        bit for bit.
        """
        s = self.sensor
        n0, n1, n2, n3 = self._noise.next()
        s0, s1, s2, s3, s4, s5 = sigma
        bias, rn, an = s.rate_bias_rad_s, s.rate_noise_rad_s, s.angle_noise_rad
        # q_b, theta_b = sum_j sigma_j g_j', sum_j sigma_j g_j, summed in mode order
        r0 = x[_Q0] - (s0 * x[_GD0] + s1 * x[_GD0 + 1] + s2 * x[_GD0 + 2]) + (bias + rn * n0)
        r1 = x[_Q1] - (s3 * x[_GD1] + s4 * x[_GD1 + 1] + s5 * x[_GD1 + 2]) + (bias + rn * n1)
        a0 = x[_TH0] - (s0 * x[_G0] + s1 * x[_G0 + 1] + s2 * x[_G0 + 2]) + an * n2
        a1 = x[_TH1] - (s3 * x[_G1] + s4 * x[_G1 + 1] + s5 * x[_G1 + 2]) + an * n3
        if self._faults:
            return self._faulty(k, t, r0, r1, a0, a1)
        q = s.quantization_rad_s
        if q > 0.0:
            r0, r1 = _quantize(r0, q), _quantize(r1, q)
        return self._delayed(_sample(k, t, r0, r1, a0, a1))

    def _delayed(self, sample: InsSample) -> InsSample:
        queue = self._queue
        queue.append(sample)
        return queue[0]

    def _faulty(
        self, k: int, t: float, r0: float, r1: float, a0: float, a1: float
    ) -> InsSample | None:
        for f in fault_schedule.active(self._faults, "ins_noise_burst", t):
            b0, b1 = self._burst_rng.standard_normal(2).tolist()
            r0, r1 = r0 + f.rate_noise_rad_s * b0, r1 + f.rate_noise_rad_s * b1
        q = self.sensor.quantization_rad_s
        if q > 0.0:
            r0, r1 = _quantize(r0, q), _quantize(r1, q)
        sample = self._delayed(_sample(k, t, r0, r1, a0, a1))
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


def _sample(k: int, t: float, r0: float, r1: float, a0: float, a1: float) -> InsSample:
    return InsSample(k, t, np.array((r0, r1)), np.array((a0, a1)), (r0, r1, a0, a1))
