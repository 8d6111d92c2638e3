"""The shared filter formulas (core/filters.py) against scipy, scalar and array alike."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from flv_ros.core.filters import (
    biquad_response,
    butter_highpass2,
    notch_coefficients,
    servo_response,
)
from flv_ros.core.vehicle import Servo

FS = 500.0
DT = 1.0 / FS
W = np.array([0.5, 3.0, 18.0, 46.0, 94.0, 700.0])  # rad/s


def test_butter_highpass2_is_scipy_butter_and_its_response_is_freqz():
    hp = butter_highpass2(8.0, DT)
    b, a = signal.butter(2, 8.0 / (math.pi * FS), "high")
    np.testing.assert_allclose(hp, [b[0], b[1], b[2], a[1], a[2]], rtol=1e-12)
    _, h = signal.freqz(b, a, worN=W, fs=2.0 * math.pi * FS)
    z = np.exp(1j * W * DT)
    # deep in the stop band the numerator 1 - 2 z^-1 + z^-2 cancels: an absolute floor
    np.testing.assert_allclose(biquad_response(hp, z), h, rtol=1e-9, atol=1e-12)
    # one implementation for a scalar and an array: the same numbers
    for k in range(W.size):
        assert biquad_response(hp, complex(z[k])) == pytest.approx(h[k], rel=1e-9, abs=1e-12)


def test_notch_coefficients_scalar_and_array_agree_and_match_bilinear():
    w0 = np.array([20.0, 50.0, 90.0])
    arr = notch_coefficients(w0, 0.0095, 0.30, DT)
    for j, w in enumerate(w0):
        sc = notch_coefficients(float(w), 0.0095, 0.30, DT)
        assert all(isinstance(c, float) for c in sc)  # plain floats stay in math
        np.testing.assert_allclose([c[j] for c in arr], sc, rtol=1e-14)
        k = w / math.tan(0.5 * w * DT)  # prewarp: s = k (1 - z^-1)/(1 + z^-1)
        b, a = signal.bilinear([1.0, 2 * 0.0095 * w, w * w], [1.0, 2 * 0.30 * w, w * w],
                               fs=k / 2.0)
        np.testing.assert_allclose(sc, [b[0] / a[0], b[1] / a[0], b[2] / a[0], a[1] / a[0],
                                        a[2] / a[0]], rtol=1e-10)


def test_servo_response_is_servo_delay_and_hold():
    servo = Servo(omega_n=60.0, zeta=0.7, max_deflection_rad=0.1, max_rate_rad_s=1.0,
                  delay_s=0.02)
    _, hs = signal.freqs([servo.omega_n**2], [1.0, 2 * servo.zeta * servo.omega_n,
                                              servo.omega_n**2], worN=W)
    zoh = (1.0 - np.exp(-1j * W * DT)) / (1j * W * DT)  # ZOH of the command, per tick
    np.testing.assert_allclose(servo_response(servo, W, DT),
                               hs * np.exp(-1j * W * servo.delay_s) * zoh, rtol=1e-10)
    assert complex(servo_response(servo, 0.0, DT)) == pytest.approx(1.0)
