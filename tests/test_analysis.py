"""Analysis: margins against python-control, the L1 norm against closed forms/scipy, the
exact frozen-error L1 small-gain check against the exact frozen loops."""

from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path

import control
import numpy as np
import pytest
from scipy import signal

from flv_ros.core.analysis import (
    FREQ_ERROR_BOUND_CL,
    FactoredLoop,
    analyze,
    controller_at,
    exact_l1,
    flex_bands,
    flex_margins,
    frequency_error_loop,
    l1_norm,
    margins,
    modal_damping,
    spectral_radius,
    structured_l1,
)
from flv_ros.core.analysis.h2 import buffet_loop, buffet_response, modal_rate_rms
from flv_ros.core.analysis.l1 import _combination
from flv_ros.core.freq_bound import load_bound
from flv_ros.core.linear_loop import StateSpace, closed_loop, frozen_loop, plant_ss
from flv_ros.core.requirements import evaluate, load_requirements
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
    assert ours.phase_crossover_rad_s == pytest.approx(wpc, rel=1e-3)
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


def test_l1_norm_second_order_closed_form():
    """g_k = r^(k-1) sin(k th)/sin th, th = pi/m: the signs change exactly every m samples,
    so sum |g_k| = (1 + r^m) / ((1 - r^m)(1 - 2 r cos th + r^2)) (closed form)."""
    r, m = 0.999, 40
    th = np.pi / m
    A = np.array([[2 * r * np.cos(th), -r * r], [1.0, 0.0]])
    ss = StateSpace(A, np.array([[1.0], [0.0]]), np.array([[1.0, 0.0]]), np.zeros((1, 1)), 0.01)
    norm, _, _, tail = l1_norm(ss)
    exact = (1 + r**m) / ((1 - r**m) * (1 - 2 * r * np.cos(th) + r * r))
    assert norm == pytest.approx(exact, rel=1e-6)
    assert tail <= 1e-6 * norm
    assert exact - norm <= tail  # the bound covers what was left out


def test_l1_norm_defective_matrix_tail_bound():
    """A Jordan block (the two equal one-pole stages of the sub-band filter are one): g_k =
    k lam^(k-1), sum = 1/(1 - lam)^2; a modal tail bound breaks down here, ours must not."""
    lam = 0.998
    A = np.array([[lam, 1.0], [0.0, lam]])
    ss = StateSpace(A, np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]]), np.zeros((1, 1)), 0.01)
    norm, _, _, tail = l1_norm(ss)
    exact = 1.0 / (1.0 - lam) ** 2
    assert tail <= 1e-6 * norm
    assert 0.0 <= exact - norm <= tail


def test_l1_norm_refuses_unstable():
    ss = StateSpace(np.array([[1.01]]), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1)), 0.01)
    with pytest.raises(ValueError):
        l1_norm(ss)


@pytest.fixture(scope="module")
def records(vehicle):
    # the L1-era designs (the issue-13 baselines: test_requirement_fields_of_every_design)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return analyze(vehicle, modes=("none", "notch", "adaptive-notch", "proposed"))


@pytest.mark.slow  # the shared analyze records: ~45 s to build
def test_pm_cost_of_proposed_below_half_degree_everywhere(records):
    for r in records:
        if r["mode"] == "proposed":
            assert r["pm_cost_deg"] <= 0.5, r
            assert r["flexible_spectral_radius"] < 1.0


@pytest.mark.slow  # the shared analyze records: ~45 s to build
def test_notch_costs_several_degrees(records):
    costs = [r["pm_cost_deg"] for r in records if r["mode"] == "notch"]
    assert min(costs) > 4.0


@pytest.mark.slow  # the shared analyze records: ~45 s to build
def test_records_have_the_json_fields(records):
    keys = {"t", "mode", "gain_margin_db", "phase_margin_deg", "delay_margin_s",
            "crossover_rad_s"}
    for r in records:
        assert keys <= set(r)
        if r["mode"] == "proposed":
            assert {"l1_norm", "l1_margin", "l1_bound"} <= set(r)
            assert r["l1_bound"] == list(load_bound().at(r["t"]))
            assert r["l1_margin"] == pytest.approx(1.0 - r["l1_norm"])
            assert r["l1_norm"] == pytest.approx(
                r["l1_grid_max"] + r["l1_interp_remainder"] + r["l1_resolve_term"])
            assert r["l1_tail_rel"] <= 1e-6
            assert r["l1_tail_bound"] <= 1e-6 * r["l1_first_order_norm"]
            assert r["eps_check_spectral_radius"] < 1.0


@pytest.mark.slow  # the shared analyze records: ~45 s to build
def test_l1_margin_positive_across_envelope(records):
    """T: L1 margin > 0 at every flight-time point with the stated bound L_j(t_k): the
    packaged table (``data/freq_error_bound.yaml``), the max |eps_used| measured on the
    controller near each point by ``flv-ros bound --seeds 20`` (frozen run, adjacent
    segments, the whole flight scored per segment, the default scenario), rounded up.
    Measured margins +0.289/+0.154/+0.187/+0.179/+0.211/+0.103/+0.219/+0.215/+0.262 at
    t = 0..150 s (with the pooled L = (8.0, 7.5, 6.0) % everywhere: -0.012 / -0.147 at
    130 / 150 s, docs/robustness.md)."""
    table = load_bound()
    prop = [r for r in records if r["mode"] == "proposed"]
    assert len(prop) == 9
    for r in prop:
        assert r["l1_bound"] == list(table.at(r["t"]))
        assert r["l1_margin"] > 0, (r["t"], r["l1_norm"], r["l1_bound"])


def test_l1_certified_mode1_error_at_liftoff(vehicle):
    """What the exact check certifies at t = 0 with modes 2/3 at 7.5 / 5.0 %: a mode-1
    error between 10.5 % (margin +0.015) and 11 % (margin -0.006); the controller's
    measured mode-1 error (``flv-ros bound --seeds 20``) is at most 7.31 % over the
    envelope.  (beta_1 = 0.5 with modes 2/3 at 4.5 / 2.5 %: between 9.5 and 10 %.)"""
    fl = frozen_loop(vehicle, 0.0, "proposed")
    assert exact_l1(fl, (0.105, 0.075, 0.05)).margin > 0
    assert exact_l1(fl, (0.11, 0.075, 0.05)).margin < 0


@pytest.mark.slow  # the shared analyze records: ~45 s to build
def test_exact_frozen_loops_stable_at_the_bound(records):
    """The exact frozen loops on the whole eps grid of L (corners included) are stable at
    every flight-time point, whether or not the small-gain bound certifies it."""
    for r in records:
        if r["mode"] == "proposed":
            assert r["l1_grid_spectral_radius"] < 1.0, r["t"]


@pytest.mark.slow  # the shared analyze records: ~45 s to build
def test_l1_margin_implies_exact_frozen_loops_stable(records):
    """Consistency of the small-gain result: where the margin is positive every exact
    frozen loop on the eps grid (corners included) has spectral radius < 1."""
    for r in records:
        if r["mode"] == "proposed" and r["l1_margin"] > 0:
            assert r["l1_grid_spectral_radius"] < 1.0, r["t"]


@pytest.mark.parametrize("eps", [(-0.3, 0.0, 0.0), (0.0, 0.3, 0.0), (0.0, 0.0, -0.3)])
def test_unstable_frozen_loop_has_loop_gain_above_one(vehicle, eps):
    """The other side of the theorem: an exact frozen loop that is unstable (measured at
    t = 0: rho 1.000106 / 1.00065 / 1.00093) must have ||H_eps||_L1 >= 1 (measured 1.60 /
    1.91 / 1.94); a smaller value would mean the loop H or its norm is wrong.  (With
    beta = (1.0, 0.5, 1.0) the single-mode loops at +-25 % are stable; with beta_1 = 0.5
    mode 1 was already unstable at -20 %.)"""
    fl = frozen_loop(vehicle, 0.0, "proposed")
    rho = spectral_radius(closed_loop(fl.plant, controller_at(fl, eps)).A)
    assert rho > 1.0
    assert l1_norm(frequency_error_loop(fl, eps))[0] >= 1.0


def test_frequency_error_loop_l1_matches_scipy_impulse(vehicle):
    """||H_eps||_L1 at a corner (t = 0) against the sum of scipy's impulse response."""
    fl = frozen_loop(vehicle, 0.0, "proposed")
    eps = -np.asarray(FREQ_ERROR_BOUND_CL)
    H = frequency_error_loop(fl, eps)
    norm, _, steps, tail = l1_norm(H)
    _, (y,) = signal.dimpulse((H.A, H.B, H.C, H.D, H.dt), n=steps + 1)
    ref = np.abs(y).sum()
    assert norm == pytest.approx(ref, rel=1e-9, abs=tail)
    assert tail <= 1e-6 * norm


def test_factored_loop_norm_matches_series_norm(vehicle):
    """||Delta S||_L1 from the convolution of the impulse responses (FactoredLoop, used on
    the grid) against l1_norm of the series connection, at t = 0 and 150 s."""
    for t in (0.0, 150.0):
        fl = frozen_loop(vehicle, t, "proposed")
        fac = FactoredLoop(closed_loop(fl.plant, fl.ctrl))
        eps = np.asarray(FREQ_ERROR_BOUND_CL) * np.array([-1.0, 1.0, -1.0])
        delta = _combination([(1.0, controller_at(fl, eps)), (-1.0, fl.ctrl)])
        norm, err = fac.norm(delta)
        ref, _, _, tail = l1_norm(frequency_error_loop(fl, eps))
        assert err <= 1e-6 * norm
        assert norm == pytest.approx(ref, rel=1e-6)
        assert norm >= ref - tail  # an upper bound


@pytest.mark.slow  # the shared analyze records: ~45 s to build
def test_first_order_unscaled_margin_positive(records):
    """First order, unscaled (max row sum, D = I) with L = 3 %: met with beta = (0.5, 0.5,
    1.0) and the damping schedule, margins +0.20 (40 s) ... +0.27 (130 s), +0.23 at 150 s
    (measured; fixed target: +0.09 at 150 s; beta_3 = 0.5: ||G||_L1 27.4-38.3, margin
    -0.15 at t = 0, xfail)."""
    m = [r["l1_first_order_margin_3pct"] for r in records if r["mode"] == "proposed"]
    assert len(m) == 9 and min(m) > 0.05, m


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


@pytest.mark.slow  # the shared analyze records: ~45 s to build
def test_structured_l1_records(records):
    for r in records:
        if r["mode"] != "proposed":
            continue
        rho, _ = structured_l1(np.array(r["l1_entrywise"]))
        assert r["l1_structured"] == pytest.approx(rho)
        assert r["l1_structured"] <= r["l1_first_order_norm"] + 1e-9  # D = I is one scaling
        assert r["l1_eps_star"] == pytest.approx(1.0 / rho)
        assert r["l1_structured_margin_20db"] > 0


@pytest.mark.xfail(reason="first order with the bound table L(t): rho(diag(L) N) > 1 "
                   "(1.04-1.30 at t = 0..150 s; the three channels' norms add; the exact "
                   "loop gain is 0.71-0.90)",
                   strict=True)
@pytest.mark.slow  # the shared analyze records: ~45 s to build
def test_first_order_structured_margin_positive_at_closed_loop_bound(records):
    assert all(r["l1_structured_margin_cl"] > 0 for r in records if r["mode"] == "proposed")


# --- requirements fields (issue 13): margins, flex margins, damping, buffet H2 ---------

def _control_margins(L, w):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sys = control.frd(control.ss(L.A, L.B, L.C, L.D, L.dt), w)
        return control.stability_margins(sys, returnall=True)


@pytest.mark.parametrize("t,mode", [(0.0, "notch"), (72.0, "proposed")])
def test_both_sided_gain_margins_match_python_control(vehicle, t, mode):
    L = frozen_loop(vehicle, t, mode).loop(rigid=True)
    ours = margins(L)
    w = np.logspace(-2, np.log10(0.99 * np.pi * FS), 6000)
    gm, _, _, wpc, _, _ = _control_margins(L, w)
    gm_db = 20 * np.log10(np.asarray(gm))  # python-control: gm = 1/|L(w_pc)|
    assert ours.gain_margin_low_db == pytest.approx(min(-gm_db[gm_db < 0]), abs=0.02)
    assert ours.gain_margin_high_db == pytest.approx(min(gm_db[gm_db > 0]), abs=0.02)


@pytest.mark.parametrize("t,mode", [(72.0, "proposed"), (150.0, "none")])
def test_flex_margins_match_python_control(vehicle, t, mode):
    fl = frozen_loop(vehicle, t, mode)
    L = fl.loop(rigid=False)
    ours = flex_margins(L, fl.model.omega)
    w = np.logspace(np.log10(5.0), np.log10(0.99 * np.pi * FS), 8000)
    _, pm, _, _, wgc, _ = _control_margins(L, w)
    pm, wgc = np.atleast_1d(pm), np.atleast_1d(wgc)
    mag = np.abs(control.ss(L.A, L.B, L.C, L.D, L.dt)(np.exp(1j * w * L.dt)))
    for (lo, hi), m in zip(flex_bands(fl.model.omega, L.dt), ours, strict=True):
        inside = (wgc >= lo) & (wgc <= hi)
        if m["type"] == "phase":
            dist = np.abs((pm[inside] + 180.0) % 360.0 - 180.0)
            assert m["value"] == pytest.approx(dist.min(), abs=0.05)
        else:
            assert not inside.any()
            band = (w >= lo) & (w <= hi)
            assert m["value"] == pytest.approx(-20 * np.log10(mag[band].max()), abs=0.05)


def _decoupled(vehicle, t):
    """The loop with the bending neither excited by the actuator nor seen by the INS."""
    fl = frozen_loop(vehicle, t, "none")
    model = replace(fl.model, kf=np.zeros(3), sigma=np.zeros(3))
    return replace(fl, model=model, plant=plant_ss(model, fl.servo, fl.dt))


def test_modal_damping_of_decoupled_modes_is_structural(vehicle):
    fl = _decoupled(vehicle, 72.0)
    assert modal_damping(fl) == pytest.approx(fl.model.zeta, rel=1e-9)


def test_buffet_h2_closed_form_of_decoupled_modes(vehicle):
    # g'' + 2 zeta w g' + w^2 g = d, d white of intensity W: var g' = W / (4 zeta w)
    fl = _decoupled(vehicle, 72.0)
    W = np.array([8e-7, 2e-6, 5e-6])
    m = fl.model
    assert modal_rate_rms(fl, W) == pytest.approx(np.sqrt(W / (4 * m.zeta * m.omega)),
                                                  rel=1e-6)


@pytest.mark.parametrize("mode", ["notch", "proposed"])
def test_buffet_h2_matches_python_control_h2norm(vehicle, mode):
    fl = frozen_loop(vehicle, 72.0, mode)
    W = np.full(3, 8e-7)
    ours = buffet_response(fl, W)
    sys = buffet_loop(fl, W)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = [control.norm(control.ss(sys.A, sys.B, sys.C[i:i + 1], sys.D[i:i + 1],
                                       sys.dt), p=2) for i in range(3)]
    assert [ours.q_T, ours.delta, ours.delta_rate] == pytest.approx(ref, rel=1e-6)


def test_buffet_h2_does_not_depend_on_the_sample_rate(vehicle):
    # the intensity is continuous-time: the reference (rigid loop on q_r, bending open
    # loop) gives the structure's response at any rate; the loop itself within 2 %
    W = np.full(3, 8e-7)
    a = [buffet_response(frozen_loop(vehicle, 72.0, "proposed", rate_hz=r), W)
         for r in (500.0, 1000.0)]
    b = [buffet_response(frozen_loop(vehicle, 72.0, "none", rate_hz=r), W,
                         open_loop_reference=True) for r in (500.0, 1000.0)]
    assert b[0].q_T == pytest.approx(b[1].q_T, rel=2e-3)
    assert a[0].q_T == pytest.approx(a[1].q_T, rel=0.02)


ISSUE13_FIELDS = {"gain_margin_low_db", "gain_margin_high_db", "phase_margin_deg",
                  "delay_margin_s", "crossover_rad_s", "modal_damping", "flex_margin",
                  "h2_q_T", "h2_delta", "h2_delta_rate", "meets"}


def _check_fields(recs, req):
    for r in recs:
        assert set(r) >= ISSUE13_FIELDS, r["mode"]
        assert len(r["modal_damping"]) == 3 and len(r["flex_margin"]) == 3
        assert all(m["type"] in ("gain", "phase") for m in r["flex_margin"])
        assert r["meets"] == evaluate(req, r, 0.5236)


@pytest.mark.parametrize("path", [None, "flv_ros/data/vehicle_benchmark.yaml"])
def test_requirement_fields_of_every_design(path):
    vehicle = load_vehicle(None if path is None else Path(__file__).parents[1] / path)
    req = load_requirements()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # classical is synthesised over the box (cached): on the default vehicle only
        recs = analyze(vehicle, times=[72.0], with_l1=False, requirements=req,
                       modes=("none", "notch", "adaptive-notch", "proposed", "oracle")
                       + (("classical",) if path is None else ()))
    _check_fields(recs, req)
    by = {r["mode"]: r for r in recs}
    # oracle and proposed are the same frozen loop (proposed at the correct estimates)
    assert by["oracle"]["h2_q_T"] == by["proposed"]["h2_q_T"]
    if path is None:
        assert by["classical"]["flexible_spectral_radius"] < 1.0


@pytest.mark.slow
def test_requirement_fields_of_robust():
    vehicle = load_vehicle()
    req = load_requirements()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        recs = analyze(vehicle, with_l1=False, requirements=req, modes=("robust",))
    _check_fields(recs, req)
    # the robust design meets the rigid requirements at every point
    for r in recs:
        assert all(r["meets"][k] for k in ("stable", "gain_margin_low", "gain_margin_high",
                                           "phase_margin", "delay_margin")), r["t"]
