"""Analysis: margins against python-control, the L1 norm against closed forms/scipy."""

from __future__ import annotations

import warnings

import control
import numpy as np
import pytest
from scipy import signal

from flv_ros.core.analysis import (
    FREQ_ERROR_BOUND_CL,
    analyze,
    l1_norm,
    margins,
    structured_l1,
)
from flv_ros.core.linear_loop import StateSpace, frozen_loop
from flv_ros.core.vehicle import load_vehicle

FS = 500.0


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle()


@pytest.mark.parametrize("t", [0.0, 72.0, 150.0])
@pytest.mark.parametrize("mode", ["none", "proposed"])
def test_margins_match_python_control(vehicle, t, mode):
    L = frozen_loop(vehicle, t, mode).loop(rigid=True)
    ours = margins(L)
    w = np.logspace(-2, np.log10(0.99 * np.pi * FS), 20000)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sys = control.ss(L.A, L.B, L.C, L.D, L.dt)
        gm, pm, _, wpc, wgc, _ = control.stability_margins(control.frd(sys, w))
    assert ours.phase_margin_deg == pytest.approx(pm, abs=0.02)
    assert ours.crossover_rad_s == pytest.approx(wgc, rel=1e-3)
    assert ours.gain_margin_db == pytest.approx(20 * np.log10(gm), abs=0.02)
    assert ours.delay_margin_s == pytest.approx(np.radians(pm) / wgc, rel=1e-3)


def test_rigid_loop_margin_is_the_design_rule(vehicle):
    m = margins(frozen_loop(vehicle, 60.0, "none").loop(rigid=True))
    # the autopilot is designed continuous-time for PM 40 deg at 2.5 rad/s incl. the delay;
    # the sampled loop adds the ZOH half-sample: 2.5 rad/s * 1 ms = 0.14 deg
    assert m.crossover_rad_s == pytest.approx(2.5, rel=2e-3)
    assert m.phase_margin_deg == pytest.approx(40.0 - np.degrees(2.5 * 0.5 / FS), abs=0.02)


def test_l1_norm_first_order_closed_form():
    a, b, c, d = 0.95, 0.3, 2.0, 0.1
    ss = StateSpace(np.array([[a]]), np.array([[b]]), np.array([[c]]), np.array([[d]]), 0.002)
    norm, _, _, tail = l1_norm(ss)
    exact = abs(d) + abs(c * b) / (1 - a)
    assert norm == pytest.approx(exact, rel=2e-6)
    assert tail <= 1e-6 * norm


def test_l1_norm_oscillator_matches_scipy_impulse():
    # a lightly damped discrete oscillator, 2 outputs: max row sum
    r, th = 0.995, 0.3
    A = np.array([[2 * r * np.cos(th), -r * r], [1.0, 0.0]])
    B = np.array([[1.0], [0.0]])
    C = np.array([[1.0, 0.5], [0.2, -1.0]])
    D = np.zeros((2, 1))
    norm, sums, _, _ = l1_norm(StateSpace(A, B, C, D, 0.01))
    _, (y,) = signal.dimpulse((A, B, C, D, 0.01), n=40000)
    ref = np.abs(y).sum(axis=0)
    np.testing.assert_allclose(sums[:, 0], ref, rtol=1e-6)
    assert norm == pytest.approx(ref.max(), rel=1e-6)


def test_l1_norm_refuses_unstable():
    ss = StateSpace(np.array([[1.01]]), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1)), 0.01)
    with pytest.raises(ValueError):
        l1_norm(ss)


@pytest.fixture(scope="module")
def records(vehicle):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return analyze(vehicle)


def test_pm_cost_of_proposed_below_half_degree_everywhere(records):
    for r in records:
        if r["mode"] == "proposed":
            assert r["pm_cost_deg"] <= 0.5, r
            assert r["flexible_spectral_radius"] < 1.0


def test_notch_costs_several_degrees(records):
    costs = [r["pm_cost_deg"] for r in records if r["mode"] == "notch"]
    assert min(costs) > 4.0


def test_records_have_the_json_fields(records):
    keys = {"t", "mode", "gain_margin_db", "phase_margin_deg", "delay_margin_s",
            "crossover_rad_s"}
    for r in records:
        assert keys <= set(r)
        if r["mode"] == "proposed":
            assert {"l1_norm", "l1_margin"} <= set(r)
            assert r["l1_tail_bound"] <= 1e-6 * r["l1_norm"]
            assert r["eps_check_spectral_radius"] < 1.0


@pytest.mark.xfail(reason="unscaled L1 (max row sum, D = I) with L = 3 % is not met: "
                   "||G||_L1 27-40 (margin down to -0.18 at t = 0); the D-scaled bound is",
                   strict=True)
def test_l1_margin_positive_across_envelope(records):
    assert all(r["l1_margin"] > 0 for r in records if r["mode"] == "proposed")


def test_structured_l1_is_the_perron_root_and_scaling_equalizes_rows():
    n = np.array([2.0, 5.0, 1.0])
    N = np.outer(n, np.ones(3))  # equal columns: rho = sum(n)
    rho, d = structured_l1(N)
    assert rho == pytest.approx(8.0, rel=1e-12)
    rows = (d[:, None] * N / d[None, :]).sum(axis=1)
    np.testing.assert_allclose(rows, rho, rtol=1e-12)
    M = np.array([[1.0, 2.0], [0.5, 3.0]])
    rho2, d2 = structured_l1(M)
    assert rho2 == pytest.approx(max(abs(np.linalg.eigvals(M))), rel=1e-12)
    np.testing.assert_allclose((d2[:, None] * M / d2[None, :]).sum(axis=1), rho2, rtol=1e-12)


def test_structured_l1_records(records):
    for r in records:
        if r["mode"] != "proposed":
            continue
        rho, _ = structured_l1(np.array(r["l1_entrywise"]))
        assert r["l1_structured"] == pytest.approx(rho)
        assert r["l1_structured"] <= r["l1_norm"] + 1e-9  # D = I is one of the scalings
        assert r["l1_eps_star"] == pytest.approx(1.0 / rho)
        # met: the margin at the 20 dB verified bound (0.5 %) is positive everywhere
        assert r["l1_structured_margin_20db"] > 0


def test_structured_l1_margin_positive_at_0db_bound(records):
    """D-scaled small gain with L = 3 %: rho(N) 26-31.5, eps* >= 3.2 % at every point."""
    assert all(r["l1_structured_margin"] > 0 for r in records if r["mode"] == "proposed")


def test_closed_loop_bound_eigen_corners_stable(records):
    """Exact frozen loops with omega_hat_j = omega_j (1 +- L_cl,j), L_cl the measured
    closed-loop bound of the controller's frequency (7 / 4.5 / 2.5 %): stable everywhere."""
    for r in records:
        if r["mode"] == "proposed":
            assert r["l1_bound_cl"] == list(FREQ_ERROR_BOUND_CL)
            assert r["eps_check_cl_spectral_radius"] < 1.0


@pytest.mark.xfail(reason="with the honest closed-loop bound L_cl = (7, 4.5, 2.5) % the "
                   "structured L1 condition is not met: rho(diag(L_cl) N) = 1.2-1.4 (the "
                   "first-order small-gain bound is conservative; eigenvalue corners hold)",
                   strict=True)
def test_structured_l1_margin_positive_at_closed_loop_bound(records):
    assert all(r["l1_structured_margin_cl"] > 0 for r in records if r["mode"] == "proposed")
