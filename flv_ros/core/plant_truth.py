"""The plant's truth at one tick: the state of both planes and what the metrics read.

A :class:`PlantTruth` is what :meth:`flv_ros.core.plant.Plant.truth` hands to the INS,
the recorder and the metrics each tick: the plant state (2, NX) in the layout of
:mod:`flv_ros.core.plant_zoh` (pitch row, yaw row), the true modal frequencies and slopes
and the wind angle.  It is immutable by convention: the plant never changes a snapshot
it has handed out, so consumers may keep it without copying.
"""

from __future__ import annotations

import numpy as np

from flv_ros.core.plant_zoh import I_DELTA, I_DRATE, I_G, I_GDOT, NX

__all__ = ["PlantTruth"]


class PlantTruth:
    """Truth at one tick, both planes (index 0 = pitch, 1 = yaw).

    ``rigid[p] = (alpha, q, theta)`` (rad, rad/s, rad); ``g``, ``g_dot`` modal coordinates
    (m, m/s); ``delta`` actual deflection (rad); ``omega`` true modal frequencies (rad/s);
    ``sigma`` mode slopes at the INS (rad/m); ``wind`` wind angle (rad).

    The state fields are views of one snapshot ``state`` (2, NX) in the plant's layout
    that nothing changes afterwards; they are made when read, because the plant takes a
    truth every tick and most consumers read only a few fields.
    """

    __slots__ = ("k", "t", "flight_time", "_x", "omega", "sigma", "_wind")

    def __init__(
        self, k: int, t: float, flight_time: float, rigid: np.ndarray, g: np.ndarray,
        g_dot: np.ndarray, delta: np.ndarray, delta_rate: np.ndarray, omega: np.ndarray,
        sigma: np.ndarray, wind: np.ndarray,
    ):
        x = np.empty((2, NX))
        x[:, 0:3] = rigid
        x[:, I_G] = g
        x[:, I_GDOT] = g_dot
        x[:, I_DELTA] = delta
        x[:, I_DRATE] = delta_rate
        self.k, self.t, self.flight_time = k, t, flight_time
        self._x = x.reshape(2 * NX)
        self.omega, self.sigma, self._wind = omega, sigma, wind

    @classmethod
    def from_state(
        cls, k: int, t: float, flight_time: float, x: np.ndarray, omega: np.ndarray,
        sigma: np.ndarray, wind: tuple[float, float] | np.ndarray,
    ) -> PlantTruth:
        """Wrap the state ``x`` (22,), which the caller never changes again (no copy)."""
        obj = object.__new__(cls)
        obj.k, obj.t, obj.flight_time = k, t, flight_time
        obj._x, obj.omega, obj.sigma, obj._wind = x, omega, sigma, wind
        return obj

    @property
    def state(self) -> np.ndarray:
        """The state (2, NX): pitch row, yaw row, columns as :data:`NX` documents."""
        return self._x.reshape(2, NX)

    @property
    def rigid(self) -> np.ndarray:  # (2, 3)
        return self._x.reshape(2, NX)[:, 0:3]

    @property
    def g(self) -> np.ndarray:  # (2, 3)
        return self._x.reshape(2, NX)[:, I_G]

    @property
    def g_dot(self) -> np.ndarray:  # (2, 3)
        return self._x.reshape(2, NX)[:, I_GDOT]

    @property
    def delta(self) -> np.ndarray:  # (2,)
        return self._x.reshape(2, NX)[:, I_DELTA]

    @property
    def delta_rate(self) -> np.ndarray:  # (2,)
        return self._x.reshape(2, NX)[:, I_DRATE]

    @property
    def wind(self) -> np.ndarray:  # (2,)
        w = self._wind
        if not isinstance(w, np.ndarray):  # the plant hands over plain floats
            w = self._wind = np.array(w)
        return w

    @property
    def q_r(self) -> np.ndarray:
        """Rigid body rates (pitch q, yaw r), rad/s."""
        return self.rigid[:, 1]

    @property
    def theta_r(self) -> np.ndarray:
        """Rigid attitude angles (pitch, yaw), rad."""
        return self.rigid[:, 2]

    def __repr__(self) -> str:
        return f"PlantTruth(k={self.k}, t={self.t!r}, state={self.state!r})"
