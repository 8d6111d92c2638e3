"""The frequency the proposed control acts at: its record in the offline loop, the
estimator's tracked frequency it is, and the bound L of the L1 check held against the
controller itself (the tracker's own tests: test_tracker.py)."""

from __future__ import annotations

import numpy as np
import pytest

from flv_ros.core.analysis import ACQUISITION_S
from flv_ros.core.closed_loop import simulate
from flv_ros.core.freq_bound import load_bound
from flv_ros.core.metrics import used_frequency_error
from flv_ros.core.scenario import load_scenario
from flv_ros.core.vehicle import load_vehicle

FS = 500.0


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
    # the estimator's omega_hat is the frequency in use wherever the component is on
    np.testing.assert_array_equal(r.omega_used[on], r.omega_hat[on])
    assert (r.acquired | ~on).all()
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
