"""Batched closed loop against the scalar simulate() (same noise, same estimator)."""

from __future__ import annotations

import numpy as np
import pytest

from flv_ros.core import closed_loop
from flv_ros.core.batch import BatchEstimator, BatchVehicle, short_window_estimator, simulate_batch
from flv_ros.core.config import load_yaml_mapping
from flv_ros.core.estimation import EstimationStage
from flv_ros.core.estimator import bands_from_table
from flv_ros.core.montecarlo import Dispersion, batch_vehicle, draw
from flv_ros.core.plant import Plant
from flv_ros.core.scenario import load_scenario
from flv_ros.core.vehicle import default_vehicle_path, load_vehicle

DUR = 2.5
TOL = 1e-9  # relative to the signal's peak: rounding (vectorized libm, summation order)


@pytest.fixture(scope="module")
def setup():
    v = load_vehicle()
    sc = load_scenario(vehicle=v)
    raw, _ = load_yaml_mapping(default_vehicle_path())
    bands = [bands_from_table(v.times, v.modal_omega(p)) for p in ("pitch", "yaw")]
    return v, sc, raw, bands


def _patch_stage(monkeypatch, bands, dur):
    class Short(EstimationStage):
        def __init__(self, vehicle, scenario, rate_hz, estimators=None):
            super().__init__(vehicle, scenario, rate_hz)
            self.estimators = [short_window_estimator(b, rate_hz, dur) for b in bands]
    monkeypatch.setattr(closed_loop, "EstimationStage", Short)


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(a)))


def test_block_draws_are_the_sequential_stream():
    a, b = np.random.default_rng([5, 2]), np.random.default_rng([5, 2])
    seq = np.concatenate([a.standard_normal(4) for _ in range(300)])
    assert np.array_equal(seq, b.standard_normal((300, 4)).ravel())


def test_batch_estimator_equals_scalar_sample_by_sample(setup):
    v, _, _, bands = setup
    fs, n = 500.0, 2500
    t = np.arange(n) / fs
    g = np.random.default_rng(1)
    q = np.stack([0.01 * np.sin(18 * t) + 0.004 * np.sin(47 * t + 1) + 1e-3 * g.standard_normal(n),
                  0.005 * np.sin(48.4 * t + 2) * (t > 1) + 1e-3 * g.standard_normal(n)], 1)
    be = BatchEstimator(bands, fs, 1, n / fs)
    sc = [short_window_estimator(b, fs, n / fs) for b in bands]
    n_lock = 0
    for k in range(n):
        be.update(q[k][None])
        w, lock = be.outputs()
        for p in (0, 1):
            o = sc[p].update(q[k, p])
            assert np.array_equal(o.lock, lock[0, p])
            np.testing.assert_allclose(w[0, p], o.omega_hat, rtol=1e-12)
            n_lock += int(o.lock.sum())
    assert n_lock > 1000


def test_batch_equals_simulate_every_mode(setup, monkeypatch):
    v, sc, raw, bands = setup
    _patch_stage(monkeypatch, bands, DUR)
    br = simulate_batch(BatchVehicle(v, 1, raw=raw), v, [sc], bands=bands, duration=DUR,
                        record_full=True)
    for i, m in enumerate(br.modes):
        r = closed_loop.simulate(v, sc, mode=m, duration=DUR)
        assert _rel(r.ins_rate, br.ins_rate[0, i]) < TOL, m
        assert _rel(r.q_T, br.rate_truth[0, i]) < TOL, m
        assert _rel(r.delta, br.delta[0, i]) < TOL, m
        assert _rel(r.rigid, br.rigid[0, i]) < TOL, m
        if r.lock is not None:
            assert np.array_equal(r.lock, br.lock[0, i]), m
            assert r.lock.any()
            np.testing.assert_allclose(br.omega_hat[0, i], r.omega_subband, rtol=1e-9)


@pytest.mark.parametrize("run", [0, 7])
def test_dispersed_run_equals_scalar_loop(setup, monkeypatch, run):
    """Plant on the dispersed vehicle, controller on the nominal one, per-run seed/noise."""
    from flv_ros.core.montecarlo import run_scenario

    v, sc, raw, bands = setup
    _patch_stage(monkeypatch, bands, DUR)
    dr = draw(11, run, Dispersion())
    bv = batch_vehicle(v, [dr], raw=raw)
    scr = run_scenario(sc, dr)
    dispersed = bv.vehicle(0)
    monkeypatch.setattr(closed_loop, "Plant", lambda veh, s: Plant(dispersed, s))
    br = simulate_batch(bv, v, [scr], modes=("none", "proposed"), bands=bands, duration=DUR,
                        record_full=True)
    for i, m in enumerate(br.modes):
        r = closed_loop.simulate(v, scr, mode=m, duration=DUR)
        assert _rel(r.ins_rate, br.ins_rate[0, i]) < TOL, m
        assert _rel(r.q_T, br.rate_truth[0, i]) < TOL, m
        assert _rel(r.delta, br.delta[0, i]) < TOL, m
        np.testing.assert_allclose(r.truth_omega[0], br.omega_true[0, 0], rtol=1e-12)


EQ_TOL = 1e-12  # relative to the signal's peak


@pytest.mark.parametrize("seed", [3, 12])
def test_batch_run_equals_scalar_run_to_1e12(setup, monkeypatch, seed):
    """One closed loop: the batch (the scalar components over a batch axis) reproduces
    ``simulate`` for every mode to 1e-12 of each signal's peak, on other seeds than the
    default (INS rate and angle noise, buffet and turbulence all drawn per seed)."""
    v, sc, raw, bands = setup
    dur = 1.5
    _patch_stage(monkeypatch, bands, dur)
    scs = sc.with_overrides(seed=seed)
    br = simulate_batch(BatchVehicle(v, 1, raw=raw), v, [scs], bands=bands, duration=dur,
                        record_full=True)
    assert br.modes == ("none", "notch", "adaptive-notch", "proposed")
    for i, m in enumerate(br.modes):
        r = closed_loop.simulate(v, scs, mode=m, duration=dur)
        for a, b in ((r.ins_rate, br.ins_rate[0, i]), (r.q_T, br.rate_truth[0, i]),
                     (r.delta, br.delta[0, i]), (r.rigid, br.rigid[0, i])):
            assert _rel(a, b) < EQ_TOL, m
        if r.lock is not None:
            assert np.array_equal(r.lock, br.lock[0, i]), m
            np.testing.assert_allclose(br.omega_hat[0, i], r.omega_subband, rtol=EQ_TOL)


BASELINES = ("oracle", "classical", "robust")
# classical: the batch and the scalar differ first at tick ~20 by the plant's rounding
# (1e-15, as for `none`); in the classical loop the difference then grows with run length
# (measured, seeds 3/12 from 71.2 s: delta 1.4e-12 / 1.0e-12 of its peak at 1.5 s,
# 1.8e-12 / 2.0e-12 at 2.5 s, 1.2e-11 / 4.7e-12 at 4 s), while its filter kernel is bit
# for bit the scalar StreamingFilter (test below): rounding amplified by the loop.
BASELINE_TOL = {"oracle": EQ_TOL, "robust": EQ_TOL, "classical": 1e-11}


def test_filter_kernel_is_the_streaming_filter_bit_for_bit():
    from flv_ros.core.batch.designs import LinearFilterKernel
    from flv_ros.core.designs.classical import StreamingFilter, classical_design
    from flv_ros.core.designs.robust import robust_table

    v = load_vehicle()
    e = robust_table(v, "pitch")[4]
    for abcd in (classical_design(v).discrete(0.002), (e["A"], e["B"], e["C"], e["D"])):
        g = np.random.default_rng(4)
        u = g.standard_normal((400, 3, 2, 2))
        kern = LinearFilterKernel.of([abcd, abcd], (3, 2, 2))
        ref = [StreamingFilter(*(np.array(m) for m in abcd)) for _ in range(12)]
        for k in range(400):
            y = kern.step(u[k]).ravel()
            assert np.array_equal(y, [f.step(x) for f, x in zip(ref, u[k].ravel(), strict=True)])


@pytest.mark.parametrize("seed", [3, 12])
def test_baselines_batch_equals_scalar_to_1e12(setup, seed):
    """The baseline kernels (oracle, classical, robust) reproduce ``simulate`` to 1e-12 of
    each signal's peak (classical: BASELINE_TOL); the run crosses the table point at 72 s,
    where robust's blend moves on to the next pair of controllers."""
    v, sc, raw, bands = setup
    dur = 1.5
    assert 72.0 in v.times
    scs = sc.with_overrides(seed=seed, flight_time_start_s=71.2)
    br = simulate_batch(BatchVehicle(v, 1, raw=raw), v, [scs], modes=BASELINES, duration=dur,
                        record_full=True)
    assert br.modes == BASELINES
    for i, m in enumerate(br.modes):
        r = closed_loop.simulate(v, scs, mode=m, duration=dur)
        for a, b in ((r.ins_rate, br.ins_rate[0, i]), (r.q_T, br.rate_truth[0, i]),
                     (r.delta, br.delta[0, i]), (r.rigid, br.rigid[0, i])):
            assert _rel(a, b) < BASELINE_TOL[m], m


def test_dispersed_baselines_equal_scalar(setup, monkeypatch):
    """On a dispersed plant: oracle fed the dispersed plant's frequencies (the scalar's
    truth patched to the dispersed vehicle), classical and robust on the nominal model."""
    from flv_ros.core import controller
    from flv_ros.core.designs.oracle import true_estimates
    from flv_ros.core.montecarlo import run_scenario

    v, sc, raw, bands = setup
    dur = 1.5
    dr = draw(11, 3, Dispersion())
    bv = batch_vehicle(v, [dr], raw=raw)
    scr = run_scenario(sc, dr)
    dispersed = bv.vehicle(0)
    monkeypatch.setattr(closed_loop, "Plant", lambda veh, s: Plant(dispersed, s))
    monkeypatch.setattr(controller, "true_estimates",
                        lambda st, s, t: true_estimates(dispersed.at(st.t), s, t))
    br = simulate_batch(bv, v, [scr], modes=BASELINES, duration=dur, record_full=True)
    for i, m in enumerate(br.modes):
        r = closed_loop.simulate(v, scr, mode=m, duration=dur)
        for a, b in ((r.q_T, br.rate_truth[0, i]), (r.delta, br.delta[0, i])):
            assert _rel(a, b) < BASELINE_TOL[m], m
    assert not np.allclose(dr["omega"], 1.0)
