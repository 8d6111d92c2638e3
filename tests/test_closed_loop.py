"""Offline closed loop: the default scenario shows the bending problem; determinism."""

import json
import subprocess
import sys

import numpy as np
import pytest

from flv_ros.core.closed_loop import simulate
from flv_ros.core.metrics import band_rms
from flv_ros.core.scenario import load_scenario
from flv_ros.core.vehicle import load_vehicle
from flv_ros.tools.summary import summarize


@pytest.fixture(scope="module")
def default_run():
    vehicle = load_vehicle()
    scenario = load_scenario(vehicle=vehicle)
    return scenario, simulate(vehicle, scenario, mode="none")


def test_plain_autopilot_feeds_bending_back(default_run):
    scenario, r = default_run
    assert r.stable
    fs = r.rate_hz
    n = len(r.t)
    for j in range(3):
        w = float(np.mean(r.truth_omega[:, 0, j]))
        early = band_rms(r.q_b[: n // 4, 0], fs=fs, omega=w)
        late = band_rms(r.q_b[3 * n // 4:, 0], fs=fs, omega=w)
        assert late > 2.0 * early, f"mode {j + 1} does not grow: {early:.2e} -> {late:.2e}"


def test_summary_matches_independent_band_rms(default_run):
    scenario, r = default_run
    s = summarize(r, scenario)
    start = int(scenario.settle_s * r.rate_hz)
    from scipy import signal

    for j in range(3):
        w = np.mean(r.truth_omega[start:, 0, j])
        sos = signal.butter(2, [0.85 * w / (2 * np.pi), 1.15 * w / (2 * np.pi)], "bandpass",
                            fs=r.rate_hz, output="sos")
        q_t = r.rigid[:, 0, 1] - r.q_b[:, 0]  # plant truth, Eq. (3) without sensor errors
        ref = np.sqrt(np.mean(signal.sosfiltfilt(sos, q_t)[start:] ** 2))
        assert s["bending_rms_q_T"][j] == pytest.approx(ref, rel=1e-12)
    assert s["peak_delta_rad"] == pytest.approx(np.max(np.abs(r.delta[:, 0])))
    assert s["stable"] is True and s["mode"] == "none" and s["rate_hz"] == 500.0


def test_lockstep_reproducibility(default_run):
    scenario, r = default_run
    again = simulate(load_vehicle(), scenario, mode="none", duration=4.0)
    n = len(again.t)
    assert np.array_equal(again.ins_rate, r.ins_rate[:n])
    assert np.array_equal(again.command, r.command[:n])


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "flv_ros.tools.cli", *args],
                          capture_output=True, text=True, cwd=cwd)


def test_sim_command_writes_outputs(tmp_path):
    out = tmp_path / "run"
    res = run_cli("sim", "--duration", "3", "--out", str(out), "--quiet")
    assert res.returncode == 0, res.stderr
    summary = json.loads((out / "summary.json").read_text())
    for key in ("mode", "rate_hz", "duration_s", "stable", "bending_rms_q_T",
                "bending_rms_delta", "peak_delta_rad"):
        assert key in summary
    assert summary["duration_s"] == 3.0 and len(summary["bending_rms_q_T"]) == 3
    data = np.load(out / "timeseries.npz")
    assert data["ins_rate"].shape == (1500, 2)
    for png in ("theta.png", "rates.png", "modes.png", "delta.png"):
        assert (out / png).read_bytes()[:4] == b"\x89PNG"


def test_unknown_mode_is_refused(tmp_path):
    res = run_cli("sim", "--mode", "magic", "--out", str(tmp_path / "x"))
    assert res.returncode == 2 and "--mode" in res.stderr
    assert not (tmp_path / "x").exists()


def test_recorded_program_and_flight_time_are_what_was_flown(default_run):
    scenario, r = default_run
    for k in range(0, len(r.t), 97):
        assert tuple(r.theta_cmd[k]) == scenario.attitude_command(r.t[k])
        assert r.flight_time[k] == scenario.flight_time(r.t[k])
    frozen = scenario.with_overrides(frozen_time=True)
    assert np.all(frozen.flight_times(r.t[:10]) == scenario.flight_time_start_s)
