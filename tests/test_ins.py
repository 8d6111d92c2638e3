"""INS model: Eq. (3) mixing, noise statistics, bias, quantization, latency, seeding."""

import numpy as np

from flv_ros.core.ins import Ins, InsSample
from flv_ros.core.plant import PlantTruth
from flv_ros.core.scenario import SensorSpec


def truth(k: int, rng: np.random.Generator) -> PlantTruth:
    return PlantTruth(
        k=k, t=k / 500.0, flight_time=60.0, rigid=rng.standard_normal((2, 3)),
        g=rng.standard_normal((2, 3)), g_dot=rng.standard_normal((2, 3)),
        delta=np.zeros(2), delta_rate=np.zeros(2), omega=np.ones((2, 3)),
        sigma=rng.standard_normal((2, 3)), wind=np.zeros(2),
    )


def test_eq3_mixing_is_exact_without_errors():
    rng = np.random.default_rng(0)
    ins = Ins(SensorSpec(), seed=1)
    for k in range(20):
        tr = truth(k, rng)
        y = ins.measure(tr)
        for p in (0, 1):
            q_b = sum(tr.sigma[p, j] * tr.g_dot[p, j] for j in range(3))
            assert abs(y.rate[p] - (tr.rigid[p, 1] - q_b)) < 1e-14
            assert abs(y.angle[p] - (tr.rigid[p, 2] - tr.sigma[p] @ tr.g[p])) < 1e-15


def test_noise_bias_statistics_and_seeding():
    rng = np.random.default_rng(0)
    zero = PlantTruth(k=0, t=0.0, flight_time=0.0, rigid=np.zeros((2, 3)), g=np.zeros((2, 3)),
                      g_dot=np.zeros((2, 3)), delta=np.zeros(2), delta_rate=np.zeros(2),
                      omega=np.ones((2, 3)), sigma=np.zeros((2, 3)), wind=np.zeros(2))
    spec = SensorSpec(rate_noise_rad_s=1e-3, angle_noise_rad=1e-4, rate_bias_rad_s=2e-3)
    a = np.array([Ins(spec, seed=5).measure(zero).rate for _ in range(1)])
    ins, ins2, ins3 = Ins(spec, seed=5), Ins(spec, seed=5), Ins(spec, seed=6)
    r1 = np.array([ins.measure(zero).rate for _ in range(20000)])
    r2 = np.array([ins2.measure(zero).rate for _ in range(20000)])
    r3 = np.array([ins3.measure(zero).rate for _ in range(20000)])
    assert np.array_equal(r1, r2) and not np.array_equal(r1, r3)
    assert np.array_equal(a[0], r1[0])
    # mean = bias, std = noise: 5-sigma bounds of the sample estimates for n = 20000
    assert np.all(np.abs(r1.mean(axis=0) - 2e-3) < 5 * 1e-3 / np.sqrt(20000))
    assert np.all(np.abs(r1.std(axis=0) / 1e-3 - 1.0) < 5 / np.sqrt(2 * 20000))
    del rng


def test_quantization_and_latency():
    rng = np.random.default_rng(1)
    spec = SensorSpec(quantization_rad_s=1e-3, latency_samples=3)
    ins = Ins(spec, seed=0)
    truths = [truth(k, rng) for k in range(10)]
    out = [ins.measure(tr) for tr in truths]
    assert [s.k for s in out] == [0, 0, 0, 0, 1, 2, 3, 4, 5, 6]
    for s in out:
        np.testing.assert_allclose(s.rate / 1e-3, np.round(s.rate / 1e-3), atol=1e-9)


def test_measure_state_equals_measure_bit_for_bit():
    """The offline loop's float path and the graph's truth path give the same samples."""
    rng = np.random.default_rng(2)
    spec = SensorSpec(rate_noise_rad_s=1e-3, angle_noise_rad=1e-4, rate_bias_rad_s=2e-3,
                      quantization_rad_s=1e-5, latency_samples=2)
    a, b = Ins(spec, seed=3), Ins(spec, seed=3)
    for k in range(50):
        tr = truth(k, rng)
        ya = a.measure(tr)
        yb = b.measure_state(tr.k, tr.t, tr.state.ravel().tolist(), tr.sigma.ravel().tolist())
        assert (ya.k, ya.t) == (yb.k, yb.t)
        assert np.array_equal(ya.rate, yb.rate) and np.array_equal(ya.angle, yb.angle)
        assert ya.floats() == yb.floats() == (*ya.rate.tolist(), *ya.angle.tolist())


def test_sample_floats_without_values():
    s = InsSample(k=1, t=0.002, rate=np.array([1.0, 2.0]), angle=np.array([3.0, 4.0]))
    assert s.values is None and s.floats() == (1.0, 2.0, 3.0, 4.0)
    assert all(type(v) is float for v in s.floats())
