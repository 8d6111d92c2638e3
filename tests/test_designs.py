"""Baseline designs of issue 13: oracle, classical, robust (time domain and linear)."""

from __future__ import annotations

import warnings

import control
import numpy as np
import pytest
from scipy import signal

from flv_ros.core.closed_loop import simulate
from flv_ros.core.designs.classical import (
    BOX,
    ClassicalDesign,
    StreamingFilter,
    classical_controller_ss,
    classical_design,
    corner_model,
)
from flv_ros.core.designs.robust import (
    BlendedController,
    generalized_plant,
    hinf_controller,
    shaped_plant,
)
from flv_ros.core.linear_loop import closed_loop, loop_at_input, plant_ss
from flv_ros.core.scenario import load_scenario
from flv_ros.core.vehicle import load_vehicle
from flv_ros.tools.summary import summarize

# oracle vs proposed on the default scenario, bending RMS per mode (measured: oracle
# -1.6 dB on mode 1 q_T, modes 2-3 within 0.3 %): oracle may exceed proposed by at most 2 %
ORACLE_TOLERANCE = 1.02


@pytest.fixture(scope="module")
def inputs():
    vehicle = load_vehicle()
    return vehicle, load_scenario(None, vehicle=vehicle)


@pytest.mark.slow
def test_oracle_has_no_more_bending_than_proposed(inputs):
    vehicle, scenario = inputs
    s = {m: summarize(simulate(vehicle, scenario, mode=m), scenario)
         for m in ("proposed", "oracle")}
    for key in ("bending_rms_q_T", "bending_rms_delta"):
        o, p = np.array(s["oracle"][key]), np.array(s["proposed"][key])
        assert np.all(o <= ORACLE_TOLERANCE * p), (key, o, p)
    assert s["oracle"]["used_freq_error_rel"] == [0.0, 0.0, 0.0]


# --- classical: the gain re-solve, the streaming filter, the design over the box ----------

DESIGN = ClassicalDesign(11.0, 0.35, 40.0, 0.3)


@pytest.mark.parametrize("t", [0.0, 72.0, 150.0])
def test_classical_resolve_keeps_crossover_and_phase_margin(inputs, t):
    vehicle, _ = inputs
    st = vehicle.at(t)
    K = classical_controller_ss(st.pitch, st.servo, DESIGN, 1 / 500,
                                crossover_rad_s=2.5, phase_margin_deg=40.0)
    L = loop_at_input(plant_ss(st.pitch, st.servo, 1 / 500, rigid=True), K)
    sys = control.ss(L.A, L.B, L.C, L.D, L.dt)
    w = np.logspace(-1, 2.5, 4000)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, pm, _, _, wgc, _ = control.stability_margins(control.frd(sys, w))
    # designed continuous-time; the ZOH half-sample and Tustin add ~0.2 deg at 2.5 rad/s
    assert wgc == pytest.approx(2.5, rel=5e-3)
    assert pm == pytest.approx(40.0, abs=0.5)


def test_streaming_filter_matches_scipy_lfilter():
    rng = np.random.default_rng(3)
    x = rng.standard_normal(500)
    f = StreamingFilter(*DESIGN.discrete(1 / 500))
    b, a = signal.bilinear(*DESIGN.tf(), fs=500.0)
    assert [f.step(v) for v in x] == pytest.approx(signal.lfilter(b, a, x), abs=1e-12)


@pytest.mark.slow
def test_classical_design_score_is_the_worst_box_damping(inputs, tmp_path, monkeypatch):
    monkeypatch.setenv("FLV_ROS_CACHE", str(tmp_path))
    vehicle, _ = inputs
    d = classical_design(vehicle)
    assert len(list(tmp_path.iterdir())) == 1
    assert classical_design(vehicle) == d  # from the cache
    # J recomputed independently: python-control's damping of every corner loop
    worst = np.inf
    for t in vehicle.times[::4]:
        st = vehicle.at(float(t))
        K = classical_controller_ss(st.pitch, st.servo, d, 1 / 500, crossover_rad_s=2.5,
                                    phase_margin_deg=40.0)
        for corner in BOX:
            mc = corner_model(st.pitch, corner)
            cl = closed_loop(plant_ss(mc, st.servo, 1 / 500), K)
            with warnings.catch_warnings():  # the delay line's poles at z = 0
                warnings.simplefilter("ignore")
                wn, zeta, _ = control.damp(control.ss(cl.A, cl.B, cl.C, cl.D, cl.dt),
                                           doprint=False)
            for w, z in zip(mc.omega, mc.zeta, strict=True):
                worst = min(worst, zeta[np.argmin(np.abs(wn - w))] / z)
    assert d.score > 0.5
    assert d.score <= worst + 1e-6


# --- robust: the synthesis against python-control's H-infinity norm ----------------------

@pytest.mark.slow
def test_robust_controller_achieves_its_gamma(inputs):
    vehicle, _ = inputs
    st = vehicle.at(150.0)
    gs = shaped_plant(st.pitch, st.servo, DESIGN, crossover_rad_s=2.5, phase_margin_deg=40.0,
                      dt=1 / 500)
    K, gamma, gamma_opt = hinf_controller(gs)
    T = generalized_plant(gs).lft(K, 1, 1)
    assert np.all(np.real(control.poles(T)) < 0)
    assert gamma_opt <= control.norm(T, "inf") <= gamma * (1 + 1e-3)


def test_blended_controller_is_the_weighted_sum(inputs):
    rng = np.random.default_rng(5)
    entry = [{"A": [[0.5]], "B": [[1.0]], "C": [[1.0]], "D": [[0.0]]},
             {"A": [[0.9]], "B": [[1.0]], "C": [[2.0]], "D": [[0.5]]}]
    times = np.array([0.0, 10.0])
    bc = BlendedController(entry, times)
    bc.schedule(2.5)
    x = rng.standard_normal(50)
    y = [bc.step(v) for v in x]
    ref = 0.75 * signal.lfilter([0.0, 1.0], [1.0, -0.5], x) + 0.25 * signal.lfilter(
        [0.5, 2.0 - 0.45], [1.0, -0.9], x)
    assert y == pytest.approx(ref, abs=1e-12)
