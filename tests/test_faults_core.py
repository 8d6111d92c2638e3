"""Fault schedule in the core: INS faults, actuator limit, modal-frequency faults."""

import math

import numpy as np
import pytest

from flv_ros.core.errors import InputError
from flv_ros.core.input_guard import InputGuard
from flv_ros.core.ins import Ins
from flv_ros.core.plant import Plant
from flv_ros.core.scenario import parse_scenario
from flv_ros.core.vehicle import load_vehicle
from tests.helpers_core import scenario_dict

VEHICLE = load_vehicle()


def scenario_with(faults, **extra):
    d = scenario_dict()
    d["faults"] = faults
    d.update(extra)
    return parse_scenario(d, source="s.yaml", vehicle=VEHICLE)


def run_ins(scenario, n=2000):
    plant = Plant(VEHICLE, scenario)
    ins = Ins(scenario.sensor, seed=scenario.seed, faults=scenario.faults)
    out = []
    for _ in range(n):
        out.append(ins.measure(plant.truth()))
        plant.step(np.zeros(2))
    return out


def test_ins_faults_dropout_nonfinite_stuck_burst():
    sc = scenario_with([
        {"kind": "ins_dropout", "start_s": 1.0, "duration_s": 0.1},
        {"kind": "ins_nonfinite", "start_s": 2.0, "duration_s": 0.02, "value": "nan"},
        {"kind": "ins_stuck", "start_s": 3.0, "duration_s": 0.05},
    ])
    out = run_ins(sc)
    dropped = [i for i, s in enumerate(out) if s is None]
    assert dropped == list(range(500, 550))
    nan_ticks = [i for i, s in enumerate(out) if s is not None and np.isnan(s.rate).all()]
    assert nan_ticks == list(range(1000, 1010))
    stuck = out[1500:1525]
    assert all(s is stuck[0] for s in stuck) and stuck[0].k == 1499
    assert out[1525].k == 1525


def test_noise_burst_raises_noise_only_in_window():
    base = run_ins(scenario_with([]), n=1500)
    burst = run_ins(scenario_with([{"kind": "ins_noise_burst", "start_s": 1.0, "duration_s": 1.0,
                                    "rate_noise_rad_s": 0.01}]), n=1500)
    diff = np.array([b.rate - a.rate for a, b in zip(base, burst, strict=True)])
    assert np.all(diff[:500] == 0.0) and np.all(diff[1000:] == 0.0)
    assert np.std(diff[500:1000]) == pytest.approx(0.01, rel=0.1)


def test_actuator_limit_and_frequency_faults_change_the_plant():
    sc = scenario_with([
        {"kind": "actuator_limit", "start_s": 0.5, "duration_s": 1.0, "limit_rad": 0.01},
        {"kind": "frequency_jump", "start_s": 2.0, "factor": 1.1},
        {"kind": "mode_shift", "start_s": 3.0, "plane": "yaw", "mode": 2, "factor": 1.5},
    ], frozen_time=True)
    plant = Plant(VEHICLE, sc)
    om0 = plant.truth().omega.copy()
    deltas = []
    for k in range(2000):
        tr = plant.step(np.array([0.2, 0.0]))  # beyond every limit: clamped
        deltas.append(tr.delta[0])
        if 400 <= k < 700:
            assert tr.delta[0] <= 0.01 + 1e-12  # limited while the fault is active
        if k == 900:
            np.testing.assert_allclose(tr.omega, om0)
    np.testing.assert_allclose(plant.truth().omega[0], om0[0] * 1.1)
    np.testing.assert_allclose(plant.truth().omega[1], om0[1] * 1.1 * np.array([1, 1.5, 1]))
    assert max(deltas[800:1000]) == pytest.approx(VEHICLE.servo.max_deflection_rad)


def test_bad_fault_entries_name_the_key():
    with pytest.raises(InputError, match=r"faults\[0\]\.kind"):
        scenario_with([{"kind": "meteor", "start_s": 1.0}])
    with pytest.raises(InputError, match=r"faults\[0\]\.limit_rad"):
        scenario_with([{"kind": "actuator_limit", "start_s": 1.0}])


def test_input_guard_reasons():
    g = InputGuard()
    assert g.check(0, [0.0, 0.0], k_expected=0) == ""
    assert g.check(0, [0.1, 0.0], k_expected=1) == "stale"
    assert g.check(1, [math.nan, 0.0], k_expected=1) == "nonfinite"
    assert g.check(9, [0.0, 0.0], k_expected=2) == "future"
    assert g.check(2, [0.0], k_expected=2) == "shape"
    assert g.check(2, [0.0, 1.0], k_expected=2) == ""
    assert g.age(10) == 8 and g.total_rejected == 4 and g.accepted == 2
