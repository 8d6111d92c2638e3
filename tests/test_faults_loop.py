"""Faults in the offline closed loop: the documented behaviour of each (issue 7)."""

import numpy as np
import pytest

from flv_ros.core.closed_loop import simulate
from flv_ros.core.controller import Controller
from flv_ros.core.estimation import EstimationStage
from flv_ros.core.ins import InsSample
from flv_ros.core.scenario import parse_scenario
from flv_ros.core.vehicle import load_vehicle
from tests.helpers_core import scenario_dict

VEHICLE = load_vehicle()
FS = 500


def scenario(faults, duration=8.0):
    d = scenario_dict()
    d.update(duration_s=duration, settle_s=2.0, faults=faults)
    return parse_scenario(d, source="s.yaml", vehicle=VEHICLE)


def test_dropout_degrades_after_timeout_and_recovers():
    sc = scenario([{"kind": "ins_dropout", "start_s": 5.0, "duration_s": 0.1}])
    r = simulate(VEHICLE, sc, mode="proposed")
    assert r.stable
    assert np.isnan(r.ins_rate[2500:2550]).all() and np.isfinite(r.ins_rate[2550:]).all()
    c = r.counters
    assert c["controller_rejected"]["missing"] == 50
    assert c["controller_degraded_ticks"] == 50 - 10  # degraded after the 10-tick timeout
    assert c["estimator_rejected"]["missing"] == 50
    assert np.isfinite(r.command).all()


def test_controller_fallback_is_rigid_law_on_held_sample():
    sc = scenario([])
    ctrl = Controller(VEHICLE, sc, mode="proposed")
    ref = Controller(VEHICLE, sc, mode="none")
    stage = EstimationStage(VEHICLE, scenario([]), FS)
    rng = np.random.default_rng(0)
    last = None
    for k in range(300):
        y = InsSample(k=k, t=k / FS, rate=1e-3 * rng.standard_normal(2), angle=np.zeros(2))
        ctrl.command(y, stage.update(y, k=k), k=k)
        last = y
    ref.command(last, None, k=299)
    for k in range(300, 300 + 120):  # 240 ms without input
        u = ctrl.command(None, stage.update(None, k=k), k=k)
    assert ctrl.degraded and ctrl.fade == 0.0
    np.testing.assert_allclose(u, ref.command(None, None, k=300 + 119), rtol=0, atol=1e-15)
    # fresh input: the vibration components fade back in over 0.2 s
    for k in range(420, 420 + 101):
        y = InsSample(k=k, t=k / FS, rate=np.zeros(2), angle=np.zeros(2))
        ctrl.command(y, stage.update(y, k=k), k=k)
    assert not ctrl.degraded and ctrl.fade == pytest.approx(1.0)


def test_nonfinite_burst_is_rejected_and_estimates_held():
    sc = scenario([{"kind": "ins_nonfinite", "start_s": 5.0, "duration_s": 0.2, "value": "inf"}])
    r = simulate(VEHICLE, sc, mode="proposed")
    assert r.stable and np.isfinite(r.command).all()
    assert r.counters["estimator_rejected"]["nonfinite"] == 100
    assert r.counters["controller_rejected"]["nonfinite"] == 100
    held = r.omega_subband[2500:2600, 0]
    assert np.all(held == held[0])  # the sub-band estimate is frozen while rejected


def test_stuck_sensor_is_stale():
    sc = scenario([{"kind": "ins_stuck", "start_s": 4.0, "duration_s": 0.1}])
    r = simulate(VEHICLE, sc, mode="proposed")
    assert r.counters["controller_rejected"]["stale"] == 50
    assert r.counters["estimator_rejected"]["stale"] == 50
    assert r.counters["controller_degraded_ticks"] == 40 and r.stable


def test_actuator_saturation_clamps_and_counts():
    sc = scenario([{"kind": "actuator_limit", "start_s": 3.0, "duration_s": 2.0,
                    "limit_rad": 0.002}])
    r = simulate(VEHICLE, sc, mode="proposed")
    assert np.max(np.abs(r.delta[1600:2500])) <= 0.002 + 1e-12
    assert r.counters["command_clamps"] > 0 and r.stable


def test_mode_out_of_band_keeps_estimates_in_band():
    sc = scenario([{"kind": "mode_shift", "start_s": 3.0, "plane": "pitch", "mode": 1,
                    "factor": 2.2}])
    r = simulate(VEHICLE, sc, mode="proposed")
    bands = EstimationStage(VEHICLE, scenario([]), FS).estimators[0].bands
    lo, hi = bands[0].lo, bands[0].hi
    assert np.all((r.omega_subband[:, 0, 0] >= lo) & (r.omega_subband[:, 0, 0] <= hi))
    assert np.isfinite(r.command).all()


def test_frequency_jump_is_reacquired():
    # with the plain autopilot the modes stay strongly present, so this isolates the
    # sub-band estimator's re-acquisition; under proposed control a suppressed mode's
    # sub-band estimate is noisier (its band SNR is low) and the tracker's FLL carries
    # the frequency
    sc = scenario([{"kind": "frequency_jump", "start_s": 4.0, "factor": 1.1}], duration=8.0)
    r = simulate(VEHICLE, sc, mode="none", with_estimator=True)
    for j in (1, 2):
        err = np.abs(r.omega_subband[:, 0, j] - r.truth_omega[:, 0, j]) / r.truth_omega[:, 0, j]
        assert err[1900:2000].max() < 0.05  # before the jump
        assert err[2010] > 0.05  # just after the jump the estimate is off
        assert np.median(err[2500:3000]) < 0.03  # re-acquired within 1 s
