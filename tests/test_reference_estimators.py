"""Comparison estimators: correct on what they can do, and beaten where the bench says."""

from __future__ import annotations

import numpy as np
import pytest

from flv_ros.bench.estimator import default_bands, rel_error, run_estimator, steady_error
from flv_ros.core.estimator import SubbandEstimator
from flv_ros.core.reference_estimators import (
    ANFCascadeEstimator,
    ESPRITEstimator,
    FFTPeakTracker,
    FullbandRLSEstimator,
    IpDFTEstimator,
    esprit_poles,
    hann_three_bin_delta,
)
from flv_ros.core.signals import buffet_signal, modal_signal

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


def test_fullband_rls_not_pinned_at_the_band_edges_with_noise():
    """The old minimal palindromic model read (60 - 46)/46 = 30.4 % on mode 2 at every SNR;
    the high-order AR is within 0.5 % of each tone at 10 dB."""
    s = modal_signal(duration=8.0, snr_db=10, seed=5)
    om, lock, _ = run_estimator(FullbandRLSEstimator(BANDS, 500.0), s.q)
    assert np.all(steady_error(rel_error(om, s.omega), s.t >= 4) <= 0.005)
    assert lock[-1].all()
    assert np.all(np.abs(om[-1] - [b.hi for b in BANDS]) > 1.0)


def test_subband_beats_ipdft_on_drift():
    d = modal_signal(duration=14.0, snr_db=20, seed=9, drift_start=2.0)
    sub, _, _ = run_estimator(SubbandEstimator(BANDS, 500.0), d.q)
    ipd, _, _ = run_estimator(IpDFTEstimator(BANDS, 500.0), d.q)
    track = (d.t >= 3.0) & (d.t <= 12.0)
    assert np.max(steady_error(rel_error(sub, d.omega), track)) < np.max(
        steady_error(rel_error(ipd, d.omega), track))


def test_esprit_poles_exact_on_noiseless_damped_sinusoids():
    """Closed form: x[n] = sum_i c_i lambda_i^n with lambda_i = exp((-zeta_i w_i + j w_i) dt)
    (real signal: conjugate pairs); ESPRIT returns exactly the six poles."""
    dt = 1.0 / 83.0
    w = np.array([18.0, 46.0, 94.0])
    zeta = np.array([0.005, 0.01, 0.02])
    s = -zeta * w + 1j * w * np.sqrt(1 - zeta**2)
    lam = np.exp(np.concatenate([s, s.conj()]) * dt)
    n = np.arange(160)
    x = np.real(np.sum(np.array([1.0, 0.7, 0.4])[:, None] * np.exp(1j * np.array(
        [0.3, 1.1, 2.0]))[:, None] * np.exp(s[:, None] * dt * n[None, :]), axis=0))
    got, _ = esprit_poles(x, 6, 40)
    got = np.sort_complex(got)
    np.testing.assert_allclose(got, np.sort_complex(lam), atol=1e-9)


@pytest.mark.parametrize("make", [ANFCascadeEstimator, ESPRITEstimator, FFTPeakTracker])
def test_new_baselines_on_three_pure_tones(make):
    """A noiseless sum of three tones: every baseline reads each tone's frequency."""
    s = modal_signal(duration=8.0, snr_db=None, seed=2)
    om, lock, _ = run_estimator(make(BANDS, 500.0), s.q)
    tol = 0.01 if make is ANFCascadeEstimator else 1e-3  # the cascade's stages interact
    assert np.all(steady_error(rel_error(om, s.omega), s.t >= 5) <= tol)
    assert lock[-1].all()


def test_fft_tracker_single_tone_exact_and_gated():
    """One tone (Hann three-bin interpolation is exact for one complex tone; the real
    tone's image adds a small bias), and noise alone never acquires (15 dB)."""
    s = modal_signal(duration=6.0, snr_db=None, seed=1, omega=(20.3, 47.1, 99.7))
    om, lock, _ = run_estimator(FFTPeakTracker(BANDS, 500.0), s.q)
    np.testing.assert_allclose(om[-1], [20.3, 47.1, 99.7], rtol=2e-4)
    rng = np.random.default_rng(0)
    _, lock, _ = run_estimator(FFTPeakTracker(BANDS, 500.0), rng.standard_normal(3000))
    assert not lock.any()


def test_anf_notch_frequency_is_the_zero_angle():
    """The cascade's stage reads omega = arccos(-a/2) fs: a tone at the nominal stays."""
    b = default_bands()
    fs = 500.0
    t = np.arange(4000) / fs
    x = np.cos(b[0].nominal * t)
    est = ANFCascadeEstimator(b[:1], fs)
    out = [est.update(v) for v in x]
    assert out[-1].omega_hat[0] == pytest.approx(b[0].nominal, rel=1e-3)


def test_buffet_signal_power_pole_and_fades():
    """Power A^2/2 per mode, spectral peak at the pole frequency, zero while absent,
    seeded bit for bit."""
    fades = (((0.0, 1.0), (1.0, 1.0)),) * 3
    s = buffet_signal(duration=400.0, snr_db=None, zeta=0.01, amplitude=(0.01, 0.0, 0.0),
                      fades=fades, seed=4, profile_times=[0.0, 1.0],
                      profile_omega=[[20.0, 46.0, 94.0]] * 2)
    assert np.var(s.q) == pytest.approx(0.01**2 / 2, rel=0.15)
    from scipy import signal as sps
    f, p = sps.welch(s.q, fs=500.0, nperseg=2**14)
    assert 2 * np.pi * f[np.argmax(p)] == pytest.approx(20.0, rel=0.01)
    d = buffet_signal(duration=10.0, seed=3)
    assert np.all(d.amplitude[(d.t > 4.2) & (d.t < 5.8), 1] == 0.0)
    assert np.all(d.amplitude[d.t < 1.45, 2] == 0.0)
    np.testing.assert_array_equal(d.q, buffet_signal(duration=10.0, seed=3).q)
    assert d.sigma == pytest.approx(0.01 / np.sqrt(2 * 10.0))


def test_references_reject_non_finite():
    for est in (FullbandRLSEstimator(BANDS, 500.0), IpDFTEstimator(BANDS, 500.0),
                ANFCascadeEstimator(BANDS, 500.0), ESPRITEstimator(BANDS, 500.0),
                FFTPeakTracker(BANDS, 500.0)):
        est.update(0.0)
        out = est.update(float("nan"))
        assert out.rejected == 1
