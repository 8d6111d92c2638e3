"""The live node graph: contract (types, rate, stamps, no loss) in real time, lockstep
determinism and equality with the offline loop, bring-up failures and signals.

Each test runs on its own ROS_DOMAIN_ID with localhost-only discovery (``ros_domain``)
and cleans the FastDDS shared-memory files of its processes.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("rclpy")

pytestmark = pytest.mark.graph
ROOT = Path(__file__).resolve().parents[1]
CONTRACT = yaml.safe_load((ROOT / "msg_schemas" / "topics.yaml").read_text())
RATE = 500.0


def _launch(**kw):

    from flv_ros.tools.launch_cmd import launch

    try:
        res = launch(echo=False, capture=True, **kw)
    finally:
        pass
    return res


def _finish(res):
    import rclpy

    if res.get("capture") is not None:
        res["capture"].destroy_node()
    rclpy.try_shutdown()


def _our_processes(domain: int) -> list[int]:
    """Live processes whose environment has our ROS_DOMAIN_ID (the test's children)."""
    found = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit() or int(proc.name) == os.getpid():
            continue
        try:
            env = (proc / "environ").read_bytes().split(b"\0")
            cmd = (proc / "cmdline").read_bytes()
        except OSError:
            continue
        if f"ROS_DOMAIN_ID={domain}".encode() in env and b"flv_ros" in cmd:
            found.append(int(proc.name))
    return found


def test_real_time_contract_rate_stamps_no_loss(ros_domain):
    from flv_ros import wire as m

    seen = {}

    def on_up(graph, cap):
        time.sleep(1.0)
        seen.update(dict(cap.get_topic_names_and_types()))

    res = _launch(timing="real-time", duration=10.0, on_up=on_up)
    try:
        assert res["status"] == 0, res.get("error")
        cap = res["capture"]
        for t in CONTRACT["topics"]:  # exists with its declared type
            assert t["name"] in seen, f"{t['name']} not in the graph"
            assert seen[t["name"]] == [t["type"]], (t["name"], seen[t["name"]])
        n = int(10.0 * RATE)
        for topic in cap.data:
            if topic == m.TOPIC_FREQUENCY_IN_USE:  # silent outside proposed (this run: none)
                assert not cap.data[topic], "frequency_in_use outside proposed mode"
                continue
            ticks = np.array([m.stamp_ns_to_tick(s, RATE) for s in cap.stamps_ns(topic)])
            assert len(ticks) == n, f"{topic}: {len(ticks)} of {n} messages"
            assert np.array_equal(ticks, np.arange(n)), f"{topic}: lost or reordered"
            arr = np.array(cap.arrival[topic])
            rate = (n - 1) / (arr[-1] - arr[0])
            assert abs(rate / RATE - 1.0) < 0.02, f"{topic}: {rate:.1f} Hz"
        # commands that miss their tick (zero-order hold) are a latency figure of the
        # benchmark (scripts/bench graph), not a contract property
        assert int(cap.health["plant"]["commands"]) == n
    finally:
        _finish(res)


def _lockstep(duration, mode):
    res = _launch(timing="lockstep", duration=duration, vibration_control=mode)
    try:
        assert res["status"] == 0, res.get("error")
        from flv_ros.core.scenario import load_scenario
        from flv_ros.core.vehicle import load_vehicle

        scen = load_scenario(vehicle=load_vehicle())
        return res["capture"].result(scen, mode), res
    finally:
        _finish(res)


def test_lockstep_deterministic_and_equal_to_offline(ros_domain):
    from flv_ros.core.closed_loop import simulate
    from flv_ros.core.controller import VIBRATION_MODES
    from flv_ros.core.scenario import load_scenario
    from flv_ros.core.vehicle import load_vehicle

    mode = "proposed" if "proposed" in VIBRATION_MODES else "none"
    duration = 3.0
    a, _ = _lockstep(duration, mode)
    b, _ = _lockstep(duration, mode)
    v = load_vehicle()
    ref = simulate(v, load_scenario(vehicle=v), mode=mode, duration=duration,
                   with_estimator=True)
    n = int(duration * RATE)
    for name in ("ins_rate", "ins_angle", "command", "delta", "rigid", "g", "g_dot",
                 "truth_omega", "omega_hat", "amplitude", "lock"):
        x, y, r = getattr(a, name), getattr(b, name), getattr(ref, name)
        assert x.shape[0] == n and np.array_equal(x, y), f"{name}: runs differ"
        assert np.array_equal(x, r), f"{name}: graph != offline (max {np.max(np.abs(x - r))})"
    if mode == "proposed":  # the controller's frequencies in use, NaN where off
        assert np.array_equal(a.omega_used, ref.omega_used, equal_nan=True)
        assert np.array_equal(a.omega_used, b.omega_used, equal_nan=True)
    # the criterion, stated explicitly
    for x, r in ((a.ins_rate, ref.ins_rate), (a.delta, ref.delta)):
        assert np.max(np.abs(x - r) / np.maximum(np.abs(r), 1e-300)) <= 1e-12


def test_bad_parameter_refused_naming_it(ros_domain):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.run(
        [sys.executable, "-m", "flv_ros.ros.plant_node", "--ros-args", "-p", "rate_hz:=1e6"],
        capture_output=True, text=True, timeout=60, env=env)
    assert p.returncode == 2
    assert "rate_hz" in p.stderr and "[10, 5000]" in p.stderr, p.stderr
    p = subprocess.run(
        [sys.executable, "-m", "flv_ros.tools.cli", "node", "controller", "--ros-args",
         "-p", "vibration_control:=magic"], capture_output=True, text=True, timeout=60, env=env)
    assert p.returncode == 2 and "vibration_control" in p.stderr, p.stderr


def test_launch_names_failed_node(ros_domain, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("estimator:\n  ros__parameters:\n    qos_depth: 3\n")
    p = subprocess.run(
        [sys.executable, "-m", "flv_ros.tools.cli", "launch", "--params", str(bad),
         "--duration", "1", "--quiet", "--start-timeout", "20"],
        capture_output=True, text=True, timeout=120, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert p.returncode != 0
    assert "estimator" in p.stderr and "qos_depth" in p.stderr, p.stderr
    assert not _our_processes(ros_domain)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_launch_signal_stops_everything(ros_domain, sig):
    from flv_ros.ros.bringup import shm_files

    before = shm_files()
    p = subprocess.Popen(
        [sys.executable, "-m", "flv_ros.tools.cli", "launch", "--mode", "real-time",
         "--duration", "300"], stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True,
        env=dict(os.environ, PYTHONPATH=str(ROOT)))
    try:
        t_end = time.monotonic() + 60
        for line in p.stderr:
            if "graph up" in line or time.monotonic() > t_end:
                break
        time.sleep(1.0)
        p.send_signal(sig)
        rc = p.wait(30)
    finally:
        if p.poll() is None:
            p.kill()
    assert rc == 130
    assert not _our_processes(ros_domain)
    assert not {f for f in shm_files() - before if "fastdds" in f and str(7400 + 250 * ros_domain)
                in f}
