r"""Shared filter formulas: one implementation each, for scalars and numpy arrays alike.

Biquad (b0, b1, b2, a1, a2), direct form II transposed, frequency response at ``z``::

    B(z) = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2)

Second-order Butterworth high-pass, Tustin with prewarp at omega_hp (k = tan(omega_hp dt/2))::

    H(s) = s^2 / (s^2 + sqrt(2) w s + w^2)
    b = [1, -2, 1] / d,  a = [1, 2 (k^2 - 1) / d, (1 - sqrt(2) k + k^2) / d],
    d = 1 + sqrt(2) k + k^2

(the same as ``scipy.signal.butter(2, ..., 'high')``).

Notch N(s) = (s^2 + 2 zeta_z w0 s + w0^2) / (s^2 + 2 zeta_p w0 s + w0^2), Tustin with
prewarp at w0 (s = K (1 - z^-1)/(1 + z^-1), K = w0 / tan(w0 dt / 2)); the formulas are in
:mod:`flv_ros.core.notch`.

Servo, transport delay and zero-order hold of the command seen from the control tick::

    H(j w) = wn^2 / ((j w)^2 + 2 zeta wn j w + wn^2) e^{-j w tau} e^{-j w dt/2} sinc(w dt / 2)

Every function takes plain floats/complex numbers or numpy arrays and broadcasts; with
plain numbers the arithmetic stays in Python's ``math``/complex (so the scalar loop's
results do not depend on numpy's vectorized libm), with arrays it is numpy's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from flv_ros.core.vehicle import Servo

Biquad = tuple[Any, Any, Any, Any, Any]


def _tan(x: Any) -> Any:
    return math.tan(x) if isinstance(x, float | int) else np.tan(x)


def biquad_response(coef: Sequence[Any], z: Any) -> Any:
    """Frequency response of the biquad ``coef`` = (b0, b1, b2, a1, a2) at ``z``.

    Parameters
    ----------
    coef : sequence of 5 floats or arrays
        The coefficients (arrays broadcast against ``z``).
    z : complex or ndarray
        Point(s) of the z-plane, typically ``exp(1j * omega * dt)``.

    Returns
    -------
    complex or ndarray
        B(z), shaped as the broadcast of ``coef`` and ``z``.
    """
    b0, b1, b2, a1, a2 = coef
    zi = 1.0 / z
    return (b0 + b1 * zi + b2 * zi * zi) / (1.0 + a1 * zi + a2 * zi * zi)


def butter_highpass2(omega_hp: float, dt: float) -> tuple[float, float, float, float, float]:
    """Second-order Butterworth high-pass, Tustin with prewarp at ``omega_hp``.

    Parameters
    ----------
    omega_hp : float
        Corner, rad/s.
    dt : float
        Sample period, s.

    Returns
    -------
    tuple of 5 floats
        (b0, b1, b2, a1, a2), module docstring.
    """
    k = math.tan(0.5 * omega_hp * dt)
    r2 = math.sqrt(2.0)
    den = 1.0 + r2 * k + k * k
    b0 = 1.0 / den
    return (b0, -2.0 * b0, b0, 2.0 * (k * k - 1.0) / den, (1.0 - r2 * k + k * k) / den)


def notch_coefficients(omega0: Any, zeta_z: float, zeta_p: float, dt: float) -> Biquad:
    """Tustin-with-prewarp biquad (b0, b1, b2, a1, a2) of the notch N(s).

    Parameters
    ----------
    omega0 : float or ndarray
        Notch centre(s), rad/s (> 0).
    zeta_z, zeta_p : float
        Damping of the zeros and of the poles.
    dt : float
        Sample period, s.

    Returns
    -------
    tuple of 5 floats or arrays
        The coefficients, shaped as ``omega0``.
    """
    k = omega0 / _tan(0.5 * omega0 * dt)
    w2, k2 = omega0 * omega0, k * k
    a0 = k2 + 2.0 * zeta_p * omega0 * k + w2
    return (
        (k2 + 2.0 * zeta_z * omega0 * k + w2) / a0,
        2.0 * (w2 - k2) / a0,
        (k2 - 2.0 * zeta_z * omega0 * k + w2) / a0,
        2.0 * (w2 - k2) / a0,
        (k2 - 2.0 * zeta_p * omega0 * k + w2) / a0,
    )


def servo_response(servo: Servo, omega: Any, dt: float) -> Any:
    """H(j omega): servo, transport delay and the zero-order hold of the command.

    Parameters
    ----------
    servo : Servo
        Natural frequency, damping and delay of the actuator.
    omega : float or ndarray
        Frequency, rad/s (omega > 0; at 0 the hold's sinc is 1).
    dt : float
        Control period, s (the zero-order hold).

    Returns
    -------
    ndarray
        Complex response, shaped as ``omega``.
    """
    omega = np.asarray(omega, dtype=float)
    s = 1j * omega
    wn, zs = servo.omega_n, servo.zeta
    half = 0.5 * omega * dt
    with np.errstate(invalid="ignore", divide="ignore"):
        sinc = np.where(half == 0.0, 1.0, np.sin(half) / half)
    zoh = np.exp(-0.5 * s * dt) * sinc
    return wn * wn / (s * s + 2.0 * zs * wn * s + wn * wn) * np.exp(-s * servo.delay_s) * zoh
