"""The frequency the proposed control acts at: first-lock refinement, its record in the
offline loop, and the bound L of the L1 check held against the controller itself."""

from __future__ import annotations

import numpy as np
import pytest

from flv_ros.core.analysis import ACQUISITION_S
from flv_ros.core.autopilot import design_gains
from flv_ros.core.closed_loop import simulate
from flv_ros.core.freq_bound import load_bound
from flv_ros.core.metrics import used_frequency_error
from flv_ros.core.scenario import load_scenario
from flv_ros.core.vehicle import load_vehicle
from flv_ros.core.vibration import DEFAULT_DESIGN, ProposedPlane

FS = 500.0
DT = 1.0 / FS


def test_used_frequency_error_skips_the_acquisition_and_the_off_samples():
    n = 1000
    truth = np.full((n, 3), 20.0)
    used = np.full((n, 3), np.nan)
    used[100:, 0] = 22.0  # on from sample 100: +10 % during the first second ...
    used[600:, 0] = 20.4  # ... then +2 %
    used[200:, 1] = 19.0  # -5 % throughout
    got = used_frequency_error(used, truth, fs=FS, after_on_s=1.0)
    assert got[0] == pytest.approx(0.02)
    assert got[1] == pytest.approx(0.05)
    assert got[2] is None
    assert used_frequency_error(used, truth, fs=FS, after_on_s=0.0)[0] == pytest.approx(0.10)
    assert used_frequency_error(used, truth, fs=FS, after_on_s=5.0)[0] is None


class _Est:
    def __init__(self, omega_hat: np.ndarray):
        self.omega_hat = omega_hat
        self.lock = np.array([False, False, False])
        self.snr_db = np.array([9.0, 0.0, 0.0])


def _plane_at(t: float) -> tuple[ProposedPlane, np.ndarray]:
    v = load_vehicle()
    state = v.at(t)
    gains = design_gains(state.pitch, state.servo, crossover_rad_s=2.5, phase_margin_deg=40.0)
    plane = ProposedPlane(FS)
    plane.update_model(state.pitch, state.servo, gains)
    return plane, np.array(state.pitch.omega, dtype=float)


def _feed(plane: ProposedPlane, est: _Est, signal: np.ndarray, lock_at: int) -> None:
    for k, q in enumerate(signal):
        est.lock = np.array([k >= lock_at, False, False])
        plane.step(float(q), est)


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
    """The estimator locks 2 % below the line (4 % below the record peak): the controller's
    first-lock frequency is the peak of the record, i.e. of an independent scipy
    periodogram of the same samples, to 0.5 %."""
    plane, nominal = _plane_at(20.0)
    w_line, x, w_peak = _line_record(nominal, 4)
    assert abs(w_peak / w_line - 1.0) < 0.03  # the reference itself finds the line
    est = _Est(np.array([0.98 * w_line, nominal[1], nominal[2]]))
    _feed(plane, est, x, lock_at=len(x) - 1)
    assert plane.state.ratio[0] * nominal[0] == pytest.approx(w_peak, rel=5e-3)
    assert np.isfinite(plane.omega_used[0])


def test_first_lock_far_from_the_record_peak_is_refused():
    """The estimator locks 12 % below the record's line (more than ``refine_agree``): the
    two disagree, the lock is refused and retried later."""
    plane, nominal = _plane_at(20.0)
    w_line, x, _ = _line_record(nominal, 4)
    _feed(plane, _Est(np.array([0.88 * w_line, nominal[1], nominal[2]])), x, lock_at=len(x) - 1)
    assert np.isnan(plane.state.ratio[0])
    assert plane.state.retry[0] == pytest.approx(DEFAULT_DESIGN.refine_retry_s)


def test_first_lock_without_a_line_is_refused_and_retried():
    """White noise only: no peak stands 10 dB over the span's median, so the first lock is
    refused (the mode stays off), and the next attempt waits ``refine_retry_s``."""
    plane, nominal = _plane_at(20.0)
    rng = np.random.default_rng(5)
    n = int(8.0 * FS)
    x = 2e-5 * rng.standard_normal(n)
    _feed(plane, _Est(nominal.copy()), x, lock_at=n - 1)
    assert np.isnan(plane.state.ratio[0])
    assert plane.state.alpha[0] == 0.0
    assert plane.state.retry[0] == pytest.approx(DEFAULT_DESIGN.refine_retry_s)


def test_offline_loop_records_the_frequency_in_use():
    v = load_vehicle()
    sc = load_scenario(vehicle=v)
    r = simulate(v, sc, mode="proposed", duration=4.0)
    assert r.omega_used is not None and r.omega_used.shape == (len(r.t), 2, 3)
    on = np.isfinite(r.omega_used)
    assert on.any()
    # off before the estimator's first lock of that mode, on from then (hold_s = inf)
    for p in (0, 1):
        for j in range(3):
            k_lock = np.flatnonzero(r.lock[:, p, j])
            if k_lock.size == 0:
                assert not on[:, p, j].any()
            elif on[:, p, j].any():
                assert np.argmax(on[:, p, j]) >= k_lock[0]
    assert simulate(v, sc, mode="none", duration=1.0).omega_used is None


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1])
def test_controller_frequency_error_within_the_l1_bound(seed):
    """The bound table L_j(t_k) the L1 check closes (``data/freq_error_bound.yaml``) holds
    for the frequency the controller acts at, from ``ACQUISITION_S`` after each mode came
    on: per flight-time point over the frozen run, the adjacent segments and the default
    scenario (both planes), the runs ``flv-ros bound`` makes."""
    from flv_ros.tools.bound_cmd import cases_for, measure_case, per_point_max

    times = tuple(float(t) for t in load_vehicle().times)
    rows = [measure_case((None, case, seed)) for case in cases_for(times)]
    measured = per_point_max(rows, times)
    table = load_bound()
    for k, t in enumerate(times):
        ok = np.isnan(measured[k]) | (measured[k] <= np.asarray(table.at(t)))
        assert ok.all(), (t, ACQUISITION_S, measured[k], table.at(t))
