"""Plant: exact ZOH discretization against scipy.signal.lsim of the same system."""

import numpy as np
import pytest
from scipy import signal

from flv_ros.core.plant import NX, Plant, PlantTruth, plane_matrices
from flv_ros.core.scenario import parse_scenario
from flv_ros.core.vehicle import Vehicle
from tests.helpers_core import scenario_dict, vehicle_dict


def frozen_setup(delay_s: float, rate_hz: float = 500.0):
    vd = vehicle_dict()
    vd["servo"]["delay_s"] = delay_s
    vehicle = Vehicle(vd, source="v")
    sd = scenario_dict()
    sd.update(frozen_time=True, flight_time_start_s=72.0, duration_s=2.0, rate_hz=rate_hz,
              settle_s=0.5, modal_excitation=[0.0, 0.0, 0.0])
    sd["wind"] = {"gusts": [{"plane": "pitch", "start_s": 0.3, "duration_s": 0.5,
                             "amplitude_rad": 0.01}]}
    return vehicle, parse_scenario(sd, source="s", vehicle=vehicle)


@pytest.mark.parametrize("delay_s", [0.02, 0.0212])
def test_frozen_linear_run_matches_lsim(delay_s):
    vehicle, scenario = frozen_setup(delay_s)
    plant = Plant(vehicle, scenario, substeps=1, limits=False)
    fs, n = 500.0, 600
    rng = np.random.default_rng(3)
    cmd = 0.004 * rng.standard_normal((n, 2))
    states, winds = [plant.x.copy()], [plant.truth().wind.copy()]
    for k in range(n):
        plant.step(cmd[k])
        states.append(plant.x.copy())
        winds.append(plant.truth().wind.copy())
    states = np.array(states)

    # independent reference: continuous pitch plane, inputs (u(t - tau), alpha_w), on a
    # fine grid where the delayed zero-order-held command is piecewise constant
    A, b_u, E = plane_matrices(vehicle.at(72.0).pitch, vehicle.servo)
    sys = signal.StateSpace(A, np.column_stack([b_u, E[:, 0]]), np.eye(NX), np.zeros((NX, 2)))
    up = 5
    h = 1.0 / (fs * up)
    tf = np.arange(n * up + 1) * h
    shift = int(round(delay_s / h))
    u_fine = np.zeros(tf.size)
    for i in range(tf.size - 1):
        j = (i - shift) // up  # command index held on this fine interval
        u_fine[i] = cmd[j, 0] if j >= 0 else 0.0
    w_fine = np.repeat(np.array(winds)[:n, 0], up)
    w_fine = np.append(w_fine, w_fine[-1])
    _, _, x_ref = signal.lsim(sys, np.column_stack([u_fine, w_fine]), tf, interp=False)
    x_ref = x_ref[::up]
    x_plant = states[:, :NX]
    scale = np.max(np.abs(x_ref), axis=0)
    scale[scale == 0] = 1.0
    rel = np.max(np.abs(x_plant - x_ref) / scale)
    assert rel < 1e-9


def test_servo_limits_clamp_and_count():
    vehicle, scenario = frozen_setup(0.02)
    plant = Plant(vehicle, scenario, substeps=4)
    for _ in range(400):
        plant.step(np.array([0.5, -0.5]))  # far beyond the 5 deg limit
    lim = vehicle.servo.max_deflection_rad
    truth = plant.truth()
    np.testing.assert_allclose(truth.delta, [lim, -lim])
    assert plant.command_clamps == 400 and plant.servo_clamps > 0
    # the rate limit bounds the slew: 5 deg at 30 deg/s takes >= 1/6 s
    plant.reset()
    deltas = [plant.step(np.array([0.05, 0.0])).delta[0] for _ in range(100)]
    assert np.max(np.diff(deltas)) * 500.0 <= vehicle.servo.max_rate_rad_s * (1 + 1e-9)


def test_plant_is_deterministic():
    vehicle, scenario = frozen_setup(0.02)
    runs = []
    for _ in range(2):
        sc = scenario.with_overrides(modal_excitation=np.array([0.01, 0.01, 0.01]),
                                     turbulence_rad=0.003)
        plant = Plant(vehicle, sc)
        runs.append(np.array([plant.step(np.array([0.001, 0.0])).g.copy() for _ in range(300)]))
    assert np.array_equal(runs[0], runs[1]) and np.any(runs[0] != 0)


def test_truth_is_a_snapshot_and_step_equals_advance():
    vehicle, scenario = frozen_setup(0.0212)
    sc = scenario.with_overrides(modal_excitation=np.array([0.01, 0.01, 0.01]),
                                 turbulence_rad=0.003)
    a, b = Plant(vehicle, sc), Plant(vehicle, sc)
    rng = np.random.default_rng(4)
    first = a.truth()
    kept, copies = [], []
    for k in range(120):
        u = 0.05 * rng.standard_normal(2)  # beyond the limits now and then
        tr = a.step(u)
        b.advance(u)
        kept.append(tr)
        copies.append(tr.state.copy())
        assert np.array_equal(b.snapshot, tr.state.ravel()) and b.k == tr.k == k + 1
        assert b.state_list == tr.state.ravel().tolist() == a.x.tolist()
        assert np.array_equal(tr.wind, b.wind(tr.t)) and tr.flight_time == sc.flight_time(tr.t)
    assert np.all(first.state == 0.0)
    for tr, c in zip(kept, copies, strict=True):  # later steps never change a truth
        assert np.array_equal(tr.state, c)
        assert np.array_equal(tr.rigid, c[:, 0:3]) and np.array_equal(tr.g_dot, c[:, 6:9])
        assert np.array_equal(tr.delta, c[:, 9]) and np.array_equal(tr.delta_rate, c[:, 10])
    assert a.servo_clamps == b.servo_clamps > 0 and a.command_clamps == b.command_clamps > 0


def test_truth_from_fields_round_trips():
    vehicle, scenario = frozen_setup(0.02)
    plant = Plant(vehicle, scenario)
    for _ in range(30):
        tr = plant.step(np.array([0.01, -0.004]))
    again = PlantTruth(k=tr.k, t=tr.t, flight_time=tr.flight_time, rigid=tr.rigid, g=tr.g,
                       g_dot=tr.g_dot, delta=tr.delta, delta_rate=tr.delta_rate,
                       omega=tr.omega, sigma=tr.sigma, wind=tr.wind)
    assert np.array_equal(again.state, tr.state) and np.array_equal(again.wind, tr.wind)
    assert np.array_equal(again.q_r, tr.rigid[:, 1])
    assert np.array_equal(again.theta_r, tr.rigid[:, 2])
