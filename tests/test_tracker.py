"""The estimator's frequency tracker (flv_ros.core.subband.tracker) against independent
computations: the first-lock frequency against scipy's periodogram of the same record,
the frequency-locked loop and the whole estimator (sub-band + tracker) against the
frequency of a tone, the batch kernel against the per-plane one."""

from __future__ import annotations

import numpy as np
import pytest

from flv_ros.core.estimation import EstimationStage
from flv_ros.core.ins import InsSample
from flv_ros.core.scenario import load_scenario
from flv_ros.core.subband.tracker import (
    DEFAULT_TRACKER,
    TrackerDesign,
    TrackerState,
    track_tick,
)
from flv_ros.core.vehicle import load_vehicle

FS = 500.0
DT = 1.0 / FS


def _tracker(t: float, design: TrackerDesign = DEFAULT_TRACKER) -> tuple[TrackerState,
                                                                          np.ndarray]:
    nominal = np.array(load_vehicle().at(t).pitch.omega, dtype=float)
    st = TrackerState(design, DT)
    st.set_nominal(nominal)
    return st, nominal


def _feed(st: TrackerState, w_hat: np.ndarray, signal: np.ndarray, lock_at: int
          ) -> tuple[np.ndarray, np.ndarray]:
    """Drive the tracker with ``signal``, mode 1 locked (band SNR 9 dB) from ``lock_at``."""
    omega = acquired = None
    snr_db = np.array([9.0, 0.0, 0.0])
    for k, q in enumerate(signal):
        lock = np.array([k >= lock_at, False, False])
        omega, acquired = track_tick(st, float(q), w_hat, lock, snr_db)
    return omega, acquired


def _line_record(nominal: np.ndarray, seed: int) -> tuple[float, np.ndarray, float]:
    """8 s of a lightly damped line (zeta 0.01, white noise through the mode: buffet-like)
    at 0.93 omega_nom,1 in white noise, and the peak of scipy's Hann periodogram of it."""
    from scipy import signal as sps

    w_line = 0.93 * nominal[0]
    rng = np.random.default_rng(seed)
    n = int(8.0 * FS)
    zeta = 0.01
    # the modal rate g' of buffet-driven bending: s / (s^2 + 2 zeta w s + w^2)
    sys_d = sps.cont2discrete(([1.0, 0.0], [1.0, 2 * zeta * w_line, w_line**2]), DT)
    line = sps.lfilter(np.ravel(sys_d[0]), sys_d[1], rng.standard_normal(n)) * 1e-3
    x = line + 2e-5 * rng.standard_normal(n)
    f, p = sps.periodogram(x, fs=FS, window="hann", nfft=1 << 16)
    band = (2 * np.pi * f > 0.7 * nominal[0]) & (2 * np.pi * f < 1.3 * nominal[0])
    return w_line, x, float(2 * np.pi * f[np.argmax(np.where(band, p, 0.0))])


def test_first_lock_takes_the_line_of_the_record():
    """The sub-band estimate locks 2 % below the line (4 % below the record peak): the
    tracker's first-lock frequency is the peak of its record, i.e. of an independent
    scipy periodogram of the same samples, to 0.5 %."""
    st, nominal = _tracker(20.0)
    w_line, x, w_peak = _line_record(nominal, 4)
    assert abs(w_peak / w_line - 1.0) < 0.03  # the reference itself finds the line
    omega, acquired = _feed(st, np.array([0.98 * w_line, nominal[1], nominal[2]]), x,
                            lock_at=len(x) - 1)
    assert acquired[0] and not acquired[1:].any()
    assert omega[0] == pytest.approx(w_peak, rel=5e-3)
    assert st.ratio[0] * nominal[0] == omega[0]


def test_first_lock_far_from_the_record_peak_is_refused():
    """The sub-band estimate locks 12 % below the record's line (more than
    ``refine_agree``): the two disagree, the lock is refused and retried later."""
    st, nominal = _tracker(20.0)
    w_line, x, _ = _line_record(nominal, 4)
    w_hat = np.array([0.88 * w_line, nominal[1], nominal[2]])
    omega, acquired = _feed(st, w_hat, x, lock_at=len(x) - 1)
    assert not acquired.any() and np.isnan(st.ratio[0])
    assert omega[0] == w_hat[0]  # not acquired: the sub-band estimate passes through
    assert st.retry[0] == pytest.approx(DEFAULT_TRACKER.refine_retry_s)


def test_first_lock_without_a_line_is_refused_and_retried():
    """White noise only: no peak stands 10 dB over the span's median, so the first lock is
    refused, and the next attempt waits ``refine_retry_s``."""
    st, nominal = _tracker(20.0)
    x = 2e-5 * np.random.default_rng(5).standard_normal(int(8.0 * FS))
    _, acquired = _feed(st, nominal.copy(), x, lock_at=len(x) - 1)
    assert not acquired.any()
    assert st.retry[0] == pytest.approx(DEFAULT_TRACKER.refine_retry_s)


def test_fll_pulls_the_tracked_frequency_onto_the_tone():
    """First lock (periodogram off) at an estimate 6 % low, then no lock: the
    frequency-locked loop on the tracker's own demodulator moves omega_track onto the
    tone, to 0.5 %, in 20 s."""
    st, nominal = _tracker(60.0, TrackerDesign(refine_window_s=0.0))
    w_true = 1.06 * nominal[0]
    rng = np.random.default_rng(2)
    k = np.arange(int(20 * FS))
    x = 1e-3 * np.sin(w_true * k * DT) + 2e-5 * rng.standard_normal(k.size)
    for i, q in enumerate(x):  # locked on tick 0 only
        lock = np.array([i == 0, False, False])
        omega, acquired = track_tick(st, float(q), nominal, lock, np.array([10.0, 0, 0]))
    assert acquired[0]
    assert omega[0] == pytest.approx(w_true, rel=5e-3)


def _run_tone(seconds: float, ratio_of_schedule: bool) -> tuple[np.ndarray, list]:
    """The whole estimator (sub-band estimator, then tracker) on pitch: a tone 4 % above
    the nominal mode 1 (following the schedule, or fixed at its t = 0 value) in white
    noise; per 0.1 s: (t, tone, omega_nom), and the pitch outputs."""
    v = load_vehicle()
    sc = load_scenario(vehicle=v)
    stage = EstimationStage(v, sc, FS)
    rng = np.random.default_rng(7)
    w0 = 1.04 * float(v.at(sc.flight_time(0.0)).pitch.omega[0])
    phi, rows, outs = 0.0, [], []
    for k in range(int(seconds * FS)):
        w_nom = float(v.at(sc.flight_time(k * DT)).pitch.omega[0])
        w = 1.04 * w_nom if ratio_of_schedule else w0
        phi += w * DT
        q = 1e-3 * np.sin(phi) + 1e-4 * rng.standard_normal(2)
        out = stage.update(InsSample(k=k, t=k * DT, rate=q, angle=np.zeros(2)), k=k)[0]
        if k % 50 == 0:
            rows.append((k * DT, w, w_nom))
            outs.append(out)
    return np.array(rows), outs


def test_estimator_tracks_a_tone_that_follows_the_schedule():
    """A tone at 1.04 omega_nom,1(t) in noise: from 10 s on the estimator's omega_hat (the
    tracked frequency) is the tone's to 1 % and the mode is acquired; omega_subband is
    the sub-band's own estimate beside it."""
    rows, outs = _run_tone(16.0, True)
    late = rows[:, 0] >= 10.0
    assert all(o.acquired[0] for o, ok in zip(outs, late, strict=True) if ok)
    err = np.array([o.omega_hat[0] for o in outs]) / rows[:, 1] - 1.0
    assert np.max(np.abs(err[late])) < 0.01
    assert any(o.omega_subband[0] != o.omega_hat[0] for o in outs)


def test_tracked_frequency_of_a_fixed_tone_lags_by_the_ratio_filter():
    """A fixed tone while the schedule rises: the held ratio r tracks omega / omega_nom(t)
    through the first-order ratio filter (time constant tau_r), so omega_track leads the
    tone by the closed-form lag tau_r (d omega_nom/dt) / omega_nom (relative); measured
    over 20-28 s, to 15 %."""
    rows, outs = _run_tone(28.0, False)
    sel = rows[:, 0] >= 20.0
    err = np.array([o.omega_hat[0] for o in outs]) / rows[:, 1] - 1.0
    rate = np.gradient(rows[:, 2], rows[:, 0]) / rows[:, 2]
    lag = DEFAULT_TRACKER.ratio_tau_s * np.mean(rate[sel])
    assert lag > 0.005  # the schedule does rise here
    assert np.mean(err[sel]) == pytest.approx(lag, rel=0.15)


def test_batch_tracker_equals_the_per_plane_tracker():
    """track_tick on a batch (R, 2, 3) gives each plane's scalar result (to 1e-12)."""
    nominal = np.array(load_vehicle().at(30.0).pitch.omega, dtype=float)
    rng = np.random.default_rng(3)
    R, n = 3, int(6 * FS)
    w_lines = nominal * rng.uniform(0.95, 1.05, size=(R, 2, 3))
    k = np.arange(n) * DT
    x = (1e-3 * np.sin(w_lines[..., 0, None] * k) + 1e-3 * np.sin(w_lines[..., 1, None] * k)
         + 5e-5 * rng.standard_normal((R, 2, n)))
    batch = TrackerState(DEFAULT_TRACKER, DT, lead=(R, 2))
    batch.set_nominal(nominal)
    single = [[TrackerState(DEFAULT_TRACKER, DT) for _ in range(2)] for _ in range(R)]
    for row in single:
        for st in row:
            st.set_nominal(nominal)
    snr = np.full((R, 2, 3), 25.0)
    for i in range(n):
        lock = np.zeros((R, 2, 3), dtype=bool)
        lock[..., :2] = i >= int(3 * FS)
        w_hat = w_lines * 0.99
        ob, ab = track_tick(batch, x[..., i], w_hat, lock, snr)
        for r in range(R):
            for p in range(2):
                os_, as_ = track_tick(single[r][p], float(x[r, p, i]), w_hat[r, p],
                                      lock[r, p], snr[r, p])
                np.testing.assert_allclose(ob[r, p], os_, rtol=1e-12, atol=0.0)
                assert np.array_equal(ab[r, p], as_)
    assert ab[..., :2].all()
