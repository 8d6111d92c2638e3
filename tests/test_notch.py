"""Notch baselines: Tustin-prewarp coefficients, depth, and the PM cost they impose."""

from __future__ import annotations

import warnings

import control
import numpy as np
import pytest
from scipy import signal

from flv_ros.core.analysis import margins
from flv_ros.core.linear_loop import frozen_loop
from flv_ros.core.notch import (
    ADAPTIVE_NOTCH,
    FIXED_NOTCH,
    AdaptiveCentres,
    NotchCascade,
    notch_analog,
    notch_coefficients,
)
from flv_ros.core.vehicle import load_vehicle

FS = 500.0


@pytest.mark.parametrize("w0", [16.5, 46.8, 93.5, 108.0])
@pytest.mark.parametrize("design", [FIXED_NOTCH, ADAPTIVE_NOTCH])
def test_coefficients_match_scipy_bilinear_with_prewarp(w0, design):
    num, den = notch_analog(w0, design.zeta_z, design.zeta_p)
    # prewarp: H'(p) = H(p K / (2 fs)) so that w0 maps exactly, then scipy's bilinear
    k = w0 / np.tan(0.5 * w0 / FS)
    scale = 2.0 * FS / k
    num_w = [num[0] / scale**2, num[1] / scale, num[2]]
    den_w = [den[0] / scale**2, den[1] / scale, den[2]]
    bz, az = signal.bilinear(num_w, den_w, fs=FS)
    bz, az = bz / az[0], az / az[0]
    b0, b1, b2, a1, a2 = notch_coefficients(w0, design.zeta_z, design.zeta_p, 1.0 / FS)
    np.testing.assert_allclose([b0, b1, b2], bz, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose([1.0, a1, a2], az, rtol=1e-10, atol=1e-12)
    # depth at w0 = 20 log10(zeta_z/zeta_p) exactly (prewarp), unity far away
    _, h = signal.freqz([b0, b1, b2], [1.0, a1, a2], worN=[w0, 0.5], fs=2 * np.pi * FS)
    assert 20 * np.log10(abs(h[0])) == pytest.approx(-design.depth_db, abs=1e-6)
    assert abs(h[1]) == pytest.approx(1.0, abs=2e-3)


def test_cascade_filters_like_scipy_lfilter():
    rng = np.random.default_rng(3)
    x = rng.standard_normal(2000)
    cas = NotchCascade()
    coefs = [notch_coefficients(w, 0.01, 0.3, 1 / FS) for w in (18.0, 47.0, 94.0)]
    cas.coefs = list(coefs)
    y = np.array([cas.step(float(v)) for v in x])
    ref = x
    for b0, b1, b2, a1, a2 in coefs:
        ref = signal.lfilter([b0, b1, b2], [1.0, a1, a2], ref)
    np.testing.assert_allclose(y, ref, rtol=1e-9, atol=1e-12)


def test_fixed_rule_covers_ten_percent_with_ten_db():
    d = FIXED_NOTCH
    w0 = 18.5
    num, den = notch_analog(w0, d.zeta_z, d.zeta_p)
    _, h = signal.freqs(num, den, worN=[0.9 * w0, 1.1 * w0])
    assert np.all(20 * np.log10(np.abs(h)) <= -9.5)


def test_adaptive_centres_hold_ratio_then_nominal():
    c = AdaptiveCentres()
    assert c.centres([10.0, 20.0, 30.0], None, None) == [10.0, 20.0, 30.0]
    assert c.centres([10.0, 20.0, 30.0], [11, 21, 31], [False] * 3) == [10.0, 20.0, 30.0]
    assert c.centres([10.0, 20.0, 30.0], [11, 21, 31], [True, False, True]) == [11, 20, 31]
    # lost lock: the held ratio follows the schedule
    out = c.centres([12.0, 20.0, 30.0], [0, 0, 0], [False] * 3)
    assert out == pytest.approx([13.2, 20.0, 31.0])


def test_notch_pm_cost_matches_python_control_and_is_several_degrees():
    v = load_vehicle()
    w = np.logspace(-2, np.log10(0.99 * np.pi * FS), 20000)
    pm = {}
    for mode in ("none", "notch", "adaptive-notch"):
        L = frozen_loop(v, 60.0, mode).loop(rigid=True)
        ours = margins(L)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sys = control.ss(L.A, L.B, L.C, L.D, L.dt)
            _, pm_c, _, _, wgc_c, _ = control.stability_margins(control.frd(sys, w))
        assert ours.phase_margin_deg == pytest.approx(pm_c, abs=0.02)
        assert ours.crossover_rad_s == pytest.approx(wgc_c, rel=1e-3)
        pm[mode] = ours.phase_margin_deg
    assert pm["none"] == pytest.approx(40.0, abs=0.3)  # the autopilot's design rule
    assert pm["none"] - pm["notch"] > 3.0
    assert pm["none"] - pm["adaptive-notch"] > 1.0
