"""Comparison estimators: correct on what they can do, and beaten where the bench says."""

from __future__ import annotations

import numpy as np
import pytest

from flv_ros.bench.estimator import default_bands, rel_error, run_estimator, steady_error
from flv_ros.core.estimator import SubbandEstimator
from flv_ros.core.reference_estimators import (
    FullbandRLSEstimator,
    IpDFTEstimator,
    hann_three_bin_delta,
)
from flv_ros.core.signals import modal_signal

BANDS = default_bands()


@pytest.mark.parametrize("cycles", [3.0, 3.37, 3.5, 3.81, 10.2])
def test_hann_three_bin_exact_for_one_complex_tone(cycles):
    n = 512
    k_ = np.arange(n)
    x = np.exp(2j * np.pi * cycles * k_ / n) * (0.5 - 0.5 * np.cos(2 * np.pi * k_ / n))
    spec = np.fft.fft(x)
    k = int(np.argmax(np.abs(spec)))
    assert k + hann_three_bin_delta(spec[k - 1], spec[k], spec[k + 1]) == pytest.approx(
        cycles, abs=1e-9)


def test_ipdft_steady_three_modes():
    s = modal_signal(duration=6.0, snr_db=20, seed=2)
    om, lock, _ = run_estimator(IpDFTEstimator(BANDS, 500.0), s.q)
    assert np.all(steady_error(rel_error(om, s.omega), s.t >= 3) <= 0.005)
    assert lock[-1].all()


def test_fullband_rls_exact_on_noise_free_three_modes():
    s = modal_signal(duration=8.0, snr_db=None, seed=2)
    om, _, _ = run_estimator(FullbandRLSEstimator(BANDS, 500.0), s.q)
    assert np.all(steady_error(rel_error(om, s.omega), s.t >= 5) <= 0.005)


def test_subband_beats_fullband_with_noise_and_ipdft_on_drift():
    s = modal_signal(duration=8.0, snr_db=10, seed=5)
    sub, _, _ = run_estimator(SubbandEstimator(BANDS, 500.0), s.q)
    full, _, _ = run_estimator(FullbandRLSEstimator(BANDS, 500.0), s.q)
    steady = s.t >= 4
    e_sub = steady_error(rel_error(sub, s.omega), steady)
    e_full = steady_error(rel_error(full, s.omega), steady)
    assert np.all(e_sub < e_full)
    d = modal_signal(duration=14.0, snr_db=20, seed=9, drift_start=2.0)
    sub, _, _ = run_estimator(SubbandEstimator(BANDS, 500.0), d.q)
    ipd, _, _ = run_estimator(IpDFTEstimator(BANDS, 500.0), d.q)
    track = (d.t >= 3.0) & (d.t <= 12.0)
    assert np.max(steady_error(rel_error(sub, d.omega), track)) < np.max(
        steady_error(rel_error(ipd, d.omega), track))


def test_references_reject_non_finite():
    for est in (FullbandRLSEstimator(BANDS, 500.0), IpDFTEstimator(BANDS, 500.0)):
        est.update(0.0)
        out = est.update(float("nan"))
        assert out.rejected == 1
