"""Proposed vibration control: realization, damping design, and the T targets in sim."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from scipy import signal

from flv_ros.core.analysis import modal_damping
from flv_ros.core.autopilot import design_gains
from flv_ros.core.closed_loop import simulate
from flv_ros.core.controller import Controller
from flv_ros.core.ins import InsSample
from flv_ros.core.linear_loop import StateSpace, frozen_loop
from flv_ros.core.metrics import bending_content
from flv_ros.core.scenario import load_scenario
from flv_ros.core.vehicle import load_vehicle
from flv_ros.core.vibration import (
    DEFAULT_DESIGN,
    ModelArrays,
    ProposedDesign,
    butter_highpass2,
    component_response,
    fixed_frame_realization,
    servo_response,
    target_zeta_v,
)

FS = 500.0
DT = 1.0 / FS


def _scheduled_target(t: float, design: ProposedDesign = DEFAULT_DESIGN) -> np.ndarray:
    """zeta_t of the pitch plane at flight time t and the exact frequencies (the schedule
    zeta_t = target_zeta - kappa max(zeta_0, 0), :func:`target_zeta_v`)."""
    st = load_vehicle().at(t)
    g = design_gains(st.pitch, st.servo, crossover_rad_s=2.5, phase_margin_deg=40.0)
    return target_zeta_v(ModelArrays.one(st.pitch, g), st.servo,
                         np.asarray(st.pitch.omega, dtype=float), DT, design)


def test_damping_schedule_credits_the_autopilot_only_where_it_damps():
    """zeta_t = target_zeta where the autopilot-only loop leaves the mode undamped (0-60 s:
    zeta_0 < 0 on every mode), lowered by zeta_0 where it damps it (measured at 150 s:
    zeta_0 = 0.0041/0.0019/0.0088, zeta_t = 0.0309/0.0331/0.0152)."""
    floor = np.array(DEFAULT_DESIGN.target_zeta)
    for t in (0.0, 20.0, 40.0, 60.0):
        np.testing.assert_array_equal(_scheduled_target(t), floor)
    z150 = _scheduled_target(150.0)
    np.testing.assert_allclose(z150, [0.0309, 0.0331, 0.0152], atol=2e-4)
    assert np.all(z150 < floor) and np.all(z150 > 0.0)


def test_highpass_matches_scipy_butter():
    b0, b1, b2, a1, a2 = butter_highpass2(8.0, DT)
    b, a = signal.butter(2, 8.0 / (np.pi * FS), btype="highpass")
    np.testing.assert_allclose([b0, b1, b2], b, rtol=1e-12)
    np.testing.assert_allclose([1.0, a1, a2], a, rtol=1e-12)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_fixed_frame_realization_matches_closed_form(n):
    c, w_hat, a = 1.3 - 0.7j, 18.5, 0.01
    A, B, C, D = fixed_frame_realization(c, w_hat, a, n, DT)
    ss = StateSpace(A, B, C, D, DT)
    unity = (1.0, 0.0, 0.0, 0.0, 0.0)
    for w in (2.5, 17.0, 18.5, 30.0):
        closed = component_response(c, w_hat, a, n, unity, w, DT)
        assert complex(ss.freqresp(np.array([w]))[0, 0, 0]) == pytest.approx(closed, rel=1e-9)
    # at the demodulated frequency the component is c (LP(1) = 1) up to the image term
    # conj(c) LP(e^{2 j w dt}), |LP| ~ (b / 2 w)^n with b = -ln(1 - a) fs
    b = -np.log(1 - a) * FS
    image = (b / (2 * w_hat)) ** n
    assert abs(component_response(c, w_hat, a, n, unity, w_hat, DT) - c) < 1.2 * image * abs(c)


def test_streaming_component_equals_lti_filter_at_frozen_estimate():
    """The demodulator (rotating frame) equals the fixed-frame LTI map at frozen omega_hat."""
    v = load_vehicle()
    from flv_ros.core.vibration import ProposedPlane

    state = v.at(60.0)
    gains = design_gains(state.pitch, state.servo, crossover_rad_s=2.5, phase_margin_deg=40.0)
    plane = ProposedPlane(FS)
    plane.update_model(state.pitch, state.servo, gains)

    class Est:  # the tracked estimate: acquired, locked
        omega_hat = state.pitch.omega
        lock = np.array([True, True, True])
        acquired = np.array([True, True, True])

    from flv_ros.core.linear_loop import proposed_component_ss

    plane.state.alpha = np.ones(3)  # full fade, as in the linear analysis
    ss = proposed_component_ss(state.pitch, state.servo, gains, state.pitch.omega, DT)
    rng = np.random.default_rng(0)
    x = rng.standard_normal(3000) * 1e-3
    y = np.array([plane.step(float(q), Est()) for q in x])
    xs = np.zeros((ss.n_states, 1))
    ref = np.empty_like(x)
    for k, q in enumerate(x):
        ref[k] = (ss.C @ xs + ss.D * q)[0, 0]
        xs = ss.A @ xs + ss.B * q
    np.testing.assert_allclose(y, ref, rtol=1e-7, atol=1e-12)


@pytest.mark.parametrize("t", [0.0, 60.0, 72.0, 150.0])
def test_joint_gains_meet_first_order_damping_target(t):
    """Sum of all components (their realization) at each omega_k: zeta_eff = zeta_t
    with zeta_eff = zeta + Re{sigma K f H F_eff}/(2 w) (independent evaluation): exactly
    with the exact solve, to 1 % with the default ridge (measured 0.3 %)."""
    from dataclasses import replace

    from flv_ros.core.linear_loop import proposed_component_ss

    v = load_vehicle()
    st = v.at(t)
    m = st.pitch
    g = design_gains(m, st.servo, crossover_rad_s=2.5, phase_margin_deg=40.0)
    for design, rel in ((replace(DEFAULT_DESIGN, gain_ridge=0.0), 1e-9), (DEFAULT_DESIGN, 1e-2)):
        comp = proposed_component_ss(m, st.servo, g, m.omega, DT, design)
        for j in range(3):
            w = float(m.omega[j])
            f = complex(comp.freqresp(np.array([w]))[0, 0, 0]) - (g.k_q + g.k_theta / (1j * w))
            s = 1j * w
            a1, a2, a3, a4 = m.tf_coefficients
            h = complex(servo_response(st.servo, w, DT))
            f_eff = f / (1 - f * h * (a1 * s + a2) / (s * s + a3 * s + a4))
            zeta = m.zeta[j] + (m.sigma[j] * m.kf[j] * h * f_eff).real / (2 * w)
            assert zeta == pytest.approx(_scheduled_target(t, design)[j], rel=rel)


def test_ridge_bounds_the_gains_of_two_close_estimates():
    """Modes 2 and 3 estimated at 61.6 / 66.0 rad/s (MC: omega_2 x 1.3, omega_3 x 0.7):
    the exact joint solve asks |c| = 11.8 and leaks |T(j omega_c)| = 0.59 into the
    crossover; the ridge keeps |c| < 8 and the leak < 0.3 (measured 7.38, 0.289) (module
    docstring).  (With the narrower mode-3 sub-band beta_3 = 0.5, before: exact 36 / 1.26,
    ridge 5.27 / 0.18.)"""
    from dataclasses import replace

    from flv_ros.core.vibration import ModelArrays, plane_gains_v

    v = load_vehicle()
    st = v.at(70.0)
    m = st.pitch
    g = design_gains(m, st.servo, crossover_rad_s=2.5, phase_margin_deg=v.phase_margin_deg)
    om = m.omega * np.array([1.0, 1.3, 0.7])
    act = np.ones(3, dtype=bool)
    exact = plane_gains_v(ModelArrays.one(m, g), st.servo, om, act, DT,
                          replace(DEFAULT_DESIGN, gain_ridge=0.0), 2.5)
    ridge = plane_gains_v(ModelArrays.one(m, g), st.servo, om, act, DT, DEFAULT_DESIGN, 2.5)
    assert np.max(np.abs(exact[0])) > 10.0 and np.max(np.abs(exact[2])) > 0.5
    assert np.max(np.abs(ridge[0])) < 8.0 and np.max(np.abs(ridge[2])) < 0.3


def test_mode_without_lock_contributes_nothing_until_first_lock():
    from flv_ros.core.vibration import ProposedPlane

    v = load_vehicle()
    state = v.at(60.0)
    gains = design_gains(state.pitch, state.servo, crossover_rad_s=2.5, phase_margin_deg=40.0)
    plane = ProposedPlane(FS)
    plane.update_model(state.pitch, state.servo, gains)

    class Est:  # the tracked estimate: mode 2 acquired and locked
        omega_hat = state.pitch.omega
        lock = np.array([False, True, False])
        acquired = np.array([False, True, False])

    rng = np.random.default_rng(1)
    for q in rng.standard_normal(800) * 1e-3:
        plane.step(float(q), Est())
        assert plane.last_components[0] == 0.0 and plane.last_components[2] == 0.0
    assert plane.last_components[1] != 0.0
    Est.lock = np.array([False, False, False])  # lost, still acquired: held, kept on
    plane.step(1e-3, Est())
    assert plane.last_components[1] != 0.0 and plane.last_components[0] == 0.0


@pytest.mark.parametrize("t", [0.0, 20.0, 40.0, 60.0, 72.0, 90.0, 110.0, 130.0, 150.0])
def test_full_loop_eigenvalues_damp_every_mode(t):
    """Eigenvalues of the full discrete loop: none destabilises, proposed damps >= 0.9 of the
    scheduled target."""
    v = load_vehicle()
    z = modal_damping(frozen_loop(v, t, "proposed"))
    assert np.all(z >= 0.9 * _scheduled_target(t))
    if 20.0 <= t <= 90.0:
        assert np.min(modal_damping(frozen_loop(v, t, "none"))) < 0.0


@pytest.mark.parametrize("t", [0.0, 60.0, 150.0])
@pytest.mark.parametrize("eps", [-0.05, -0.03, 0.03, 0.05])
def test_frozen_frequency_error_keeps_modes_damped(t, eps):
    """Full-loop eigenvalues with every omega_hat off by eps (not the first-order formula)."""
    v = load_vehicle()
    w = v.at(t).pitch.omega * (1 + eps)
    z = modal_damping(frozen_loop(v, t, "proposed", omega_hat=w))
    floor = 0.4 * _scheduled_target(t) if abs(eps) <= 0.03 else 0.0
    assert np.all(z > floor)


def test_controller_is_deterministic_and_replayable():
    v = load_vehicle()
    sc = load_scenario(vehicle=v)
    from flv_ros.core.estimation import EstimationStage

    outs = []
    for _ in range(2):
        ctrl = Controller(v, sc, mode="proposed")
        stage = EstimationStage(v, sc, FS)
        rng = np.random.default_rng(5)
        seq = []
        for k in range(1500):
            rate = 1e-3 * np.sin(18.5 * k * DT) + 1e-4 * rng.standard_normal(2)
            s = InsSample(k=k, t=k * DT, rate=rate, angle=np.zeros(2))
            seq.append(ctrl.command(s, stage.update(s, k=k)).copy())
        outs.append(np.array(seq))
    assert np.array_equal(outs[0], outs[1])


@pytest.fixture(scope="module")
def default_runs():
    v = load_vehicle()
    sc = load_scenario(vehicle=v)
    runs = {m: simulate(v, sc, mode=m) for m in ("none", "notch", "adaptive-notch", "proposed")}
    return sc, runs


def _content(run, sc, signal_name):
    start = int(sc.settle_s * run.rate_hz)
    x = run.q_T[:, 0] if signal_name == "q" else run.delta[:, 0]  # plant truth (DESIGN §7)
    return np.array(bending_content(x, run.truth_omega[:, 0, :], fs=run.rate_hz,
                                    start_index=start))


def test_proposed_suppression_default_scenario(default_runs):
    """>= 20 dB on every mode of q_T (plant truth) and delta (DESIGN §7).  Measured,
    zeta_t = (0.035, 0.035, 0.024), beta = (0.5, 0.5, 1.0): q [-28.1, -26.5, -20.8],
    delta [-24.5, -24.2, -21.2] dB (beta_3 = 0.5: mode 3 -20.4 / -20.7); the
    full-information front of the mode-3 band allows -21.8 dB on both (docs/vibration.md)."""
    sc, runs = default_runs
    assert all(r.stable for r in runs.values())
    q = 20 * np.log10(_content(runs["proposed"], sc, "q") / _content(runs["none"], sc, "q"))
    d = 20 * np.log10(_content(runs["proposed"], sc, "d") / _content(runs["none"], sc, "d"))
    assert np.all(q <= -20.0), q
    assert np.all(d <= -20.0), d


def test_proposed_beats_better_notch_on_q_T(default_runs):
    sc, runs = default_runs
    q = {m: _content(r, sc, "q") for m, r in runs.items()}
    best_notch = np.minimum(q["notch"], q["adaptive-notch"])
    assert np.all(q["proposed"] <= best_notch)


@functools.cache
def _frozen_runs(t: float) -> tuple[np.ndarray, np.ndarray, dict]:
    """(q_T dB, delta dB per mode of proposed against none, none's summary) frozen at t;
    cached: the 20 s simulations of each frozen point run once per session (read only)."""
    from flv_ros.tools.summary import summarize

    v = load_vehicle()
    sc = load_scenario(vehicle=v).with_overrides(flight_time_start_s=float(t), frozen_time=True)
    s = {m: summarize(simulate(v, sc, mode=m), sc) for m in ("none", "proposed")}
    q = 20 * np.log10(np.array(s["proposed"]["bending_rms_q_T"]) / s["none"]["bending_rms_q_T"])
    d = 20 * np.log10(np.array(s["proposed"]["bending_rms_delta"])
                      / s["none"]["bending_rms_delta"])
    return q, d, s["none"]


@pytest.mark.parametrize("t", [60.0, 72.0])
def test_frozen_time_max_q_suppression_20db(t):
    """Frozen at t = 60 / 72 s: >= 20 dB on every mode of q_T and delta.  Measured
    (zeta_t = (0.035, 0.035, 0.024), beta = (0.5, 0.5, 1.0)): t = 60 q 27.9/33.0/28.0,
    delta 24.7/30.7/28.2; t = 72 q 26.1/22.8/20.8, delta 22.1/20.7/21.3 (beta_3 = 0.5:
    t = 72 q 24.5/22.8/20.3, delta 20.6/20.6/20.8; front of mode 3 at 72 s: 21.7)."""
    q, d, _ = _frozen_runs(t)
    assert np.all(q <= -20.0), q
    assert np.all(d <= -20.0), d


BEYOND_FRONT = (0.0, 20.0, 40.0, 90.0, 110.0, 130.0, 150.0)


@pytest.mark.slow
@pytest.mark.parametrize("t", BEYOND_FRONT)
def test_frozen_time_target_is_beyond_any_control(t):
    """At these frozen points no controller, not even one that knows the buffet force,
    can lower both the q_T and the delta content of some mode by 20 dB against ``none``
    (:class:`flv_ros.core.metrics.BuffetFront`, with none's simulated contents): the
    best joint suppression of the limiting mode is above -20 dB.  Measured (limiting mode:
    dB): 0 s m2 -6.9, 20 s m1 -15.6, 40 s m1 -18.8, 90 s m3 -7.1, 110 s m3 -5.8,
    130 s m3 -4.9, 150 s m3 -0.5."""
    from flv_ros.core.metrics import buffet_front

    _, _, none = _frozen_runs(t)
    v = load_vehicle()
    st = v.at(t)
    sc = load_scenario(vehicle=v)
    best = [buffet_front(st.pitch, st.servo, j, fs=FS, buffet_rms=float(sc.modal_excitation[j]))
            .best_joint_db(none["bending_rms_q_T"][j], none["bending_rms_delta"][j])
            for j in range(3)]
    assert max(best) > -20.0, best


@pytest.mark.slow
@pytest.mark.xfail(reason="physically out of reach under the defined scenario: at these "
                   "points the full-information front (test above) stays above -20 dB on "
                   "some mode, see docs/vibration.md", strict=True)
@pytest.mark.parametrize("t", BEYOND_FRONT)
def test_frozen_time_every_point_20db(t):
    q, d, _ = _frozen_runs(t)
    assert np.all(q <= -20.0) and np.all(d <= -20.0), (q, d)


def test_two_plane_kernel_equals_each_plane_alone_bit_for_bit():
    """The controller runs pitch and yaw as one ProposedPlanes over the plane axis; each
    plane of it equals a ProposedPlane run alone on the same inputs, bit for bit, through
    acquisitions, lock losses (fade and hold), a tick without an estimate and a model
    update."""
    from flv_ros.core.vibration import DEFAULT_DESIGN, ModelArrays, ProposedPlane
    from flv_ros.core.vibration.planes import ProposedPlanes

    v = load_vehicle()
    rng = np.random.default_rng(7)
    planes = [ProposedPlane(FS), ProposedPlane(FS)]
    kern = ProposedPlanes(DEFAULT_DESIGN, DT, v.crossover_rad_s, lead=(2,))

    def update(t: float) -> None:
        st = v.at(t)
        models = [st.pitch, st.yaw]
        gains = [design_gains(m, st.servo, crossover_rad_s=v.crossover_rad_s,
                              phase_margin_deg=v.phase_margin_deg) for m in models]
        for p in (0, 1):
            planes[p].update_model(models[p], st.servo, gains[p])
        kern.state.set_model(st.servo, ModelArrays.of(models, gains))

    class Est:
        def __init__(self, w, acquired, lock):
            self.omega_hat, self.acquired, self.lock = w, acquired, lock

    update(60.0)
    n = 4000
    t = np.arange(n) * DT
    w0 = np.array([v.at(60.0).pitch.omega, v.at(60.0).yaw.omega])
    tones = np.sin(w0[:, :, None] * 1.03 * t).sum(axis=1)  # (2, n): a line per mode
    rate = (1e-3 * tones + 2e-4 * rng.standard_normal((2, n))).T
    for k in range(n):
        if k == 2000:
            update(61.0)
        if k == 1000:  # no estimate this tick: the high-pass only
            kern.skip(rate[k])
            for p in (0, 1):
                assert planes[p].step(float(rate[k, p]), None) == 0.0
            continue
        w = w0 * (1.0 + 0.02 * np.sin(0.3 * t[k]))
        acquired = np.array([[k > 200, k > 900, k > 1500], [k > 400, k > 100, k > 2500]])
        lock = acquired & np.array([[True, k < 3000, True], [k % 700 < 500, True, True]])
        u, dkt, dkq = kern.step(rate[k], w, acquired, lock)
        for p in (0, 1):
            assert planes[p].step(float(rate[k, p]), Est(w[p], acquired[p], lock[p])) == u[p]
            assert planes[p].gain_correction == (dkt[p], dkq[p])
            assert np.array_equal(planes[p].omega_used, kern.state.omega_used[p])
    assert np.all(kern.state.alpha[:, :2] > 0.0) and np.any(u != 0.0)
