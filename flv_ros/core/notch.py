r"""Notch-filter baselines: fixed (scheduled on the nominal model) and adaptive notches.

Both put a cascade of three 2nd-order notches, one per bending mode, in series on the
INS rate q_T and on the INS angle theta_T before the rigid law (DESIGN §4 (b), (c))::

    N_j(s) = (s^2 + 2 zeta_z omega_0 s + omega_0^2) / (s^2 + 2 zeta_p omega_0 s + omega_0^2)

Depth at omega_0 is 20 log10(zeta_z / zeta_p) dB; at omega = omega_0 (1 + x), x small,
|N_j| ~ sqrt(x^2 + zeta_z^2) / sqrt(x^2 + zeta_p^2), so the attenuation is at least A dB
over |x| <= x_w when zeta_p >= x_w sqrt(10^{A/10} - 1) (zeta_z << x_w).

Design rule (stated, used by both baselines):

* ``notch`` (fixed): omega_0 = the nominal modal frequency of the vehicle table at the
  current flight time (scheduled like the autopilot gains, not adaptive); width to cover
  a +-10 % modal-frequency uncertainty with >= 10 dB: zeta_p = 0.1 * 3 = 0.30; depth
  30 dB: zeta_z = zeta_p 10^{-30/20} = 0.0095.
* ``adaptive-notch``: omega_0 = the sub-band estimate omega_hat_j while locked (over a loss
  of lock the last locked value is held as a ratio to the nominal schedule, as in
  :mod:`flv_ros.core.vibration`; before the first lock: the nominal value);
  width to cover the estimator's +-3 % error bound with >= 10 dB: zeta_p = 0.03 * 3 =
  0.09, depth 30 dB: zeta_z = 0.0028 (Oh/Choi style).

Discretization: Tustin with prewarping at omega_0 (the notch centre maps exactly),
s = K (1 - z^-1)/(1 + z^-1), K = omega_0 / tan(omega_0 dt / 2)::

    b = [K^2 + 2 zeta_z omega_0 K + omega_0^2,  2 (omega_0^2 - K^2),
         K^2 - 2 zeta_z omega_0 K + omega_0^2] / a0
    a = [1, 2 (omega_0^2 - K^2) / a0, (K^2 - 2 zeta_p omega_0 K + omega_0^2) / a0]
    a0 = K^2 + 2 zeta_p omega_0 K + omega_0^2

identical to ``scipy.signal.bilinear(..., fs)`` of the prewarped analog prototype (tested);
:func:`flv_ros.core.filters.notch_coefficients` computes it (scalar and batch).
The filters are direct form II transposed; coefficient changes keep the state.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from flv_ros.core.filters import notch_coefficients

__all__ = ["ADAPTIVE_NOTCH", "FIXED_NOTCH", "AdaptiveCentres", "NotchCascade", "NotchDesign",
           "NotchPlane", "notch_analog", "notch_coefficients"]

N_MODES = 3


@dataclass(frozen=True)
class NotchDesign:
    """Notch width (zeta_p) and depth (dB) of one baseline."""

    zeta_p: float
    depth_db: float = 30.0

    @property
    def zeta_z(self) -> float:
        return self.zeta_p * 10.0 ** (-self.depth_db / 20.0)


FIXED_NOTCH = NotchDesign(zeta_p=0.30)
ADAPTIVE_NOTCH = NotchDesign(zeta_p=0.09)


def notch_analog(omega0: float, zeta_z: float, zeta_p: float) -> tuple[list[float], list[float]]:
    """(num, den) of the analog notch N(s), highest power first."""
    return [1.0, 2.0 * zeta_z * omega0, omega0**2], [1.0, 2.0 * zeta_p * omega0, omega0**2]


class NotchCascade:
    """Three notches in series on one signal (DF-II transposed)."""

    def __init__(self) -> None:
        unity = (1.0, 0.0, 0.0, 0.0, 0.0)
        self.coefs: list[tuple[float, float, float, float, float]] = [unity] * N_MODES
        self.reset()

    def reset(self) -> None:
        self._s = [[0.0, 0.0] for _ in range(N_MODES)]

    def step(self, x: float) -> float:
        for (b0, b1, b2, a1, a2), s in zip(self.coefs, self._s, strict=True):
            y = b0 * x + s[0]
            s[0] = b1 * x - a1 * y + s[1]
            s[1] = b2 * x - a2 * y
            x = y
        return x


class NotchPlane:
    """Notches on q_T and theta_T of one plane, centred at ``centres`` (rad/s)."""

    def __init__(self, rate_hz: float, design: NotchDesign):
        self.dt = 1.0 / rate_hz
        self.design = design
        self.rate = NotchCascade()
        self.angle = NotchCascade()
        self.centres = [float("nan")] * N_MODES

    def set_centres(self, centres: Sequence[float]) -> None:
        d = self.design
        for j, w in enumerate(centres):
            w = float(w)
            if w != self.centres[j]:
                self.centres[j] = w
                c = notch_coefficients(w, d.zeta_z, d.zeta_p, self.dt)
                self.rate.coefs[j] = c
                self.angle.coefs[j] = c

    def step(self, rate: float, angle: float) -> tuple[float, float]:
        return self.rate.step(rate), self.angle.step(angle)


class AdaptiveCentres:
    """Centre selection of the adaptive notch: locked omega_hat, held, or nominal."""

    def __init__(self) -> None:
        self.held = [float("nan")] * N_MODES  # omega_hat / nominal at the last lock

    def centres(self, nominal: Sequence[float], omega_hat: Sequence[float] | None,
                lock: Sequence[bool] | None) -> list[float]:
        """Centres: the sub-band ``omega_hat`` while ``lock``, else the held ratio times the
        nominal schedule (``omega_hat``, ``lock`` None: no estimate)."""
        out = []
        for j in range(N_MODES):
            nom = float(nominal[j])
            if lock is not None and bool(lock[j]):
                w = float(omega_hat[j])
                self.held[j] = w / nom
                out.append(w)
                continue
            h = self.held[j]
            out.append(nom if h != h else h * nom)
        return out
