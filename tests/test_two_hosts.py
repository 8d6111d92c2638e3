"""The graph split across two hosts (issue 7 item 5): plant + INS in one network
namespace, estimator + controller in another, joined by a veth pair; FastDDS over UDPv4
only (shared memory would cross namespaces on one kernel, real hosts have none) with
static unicast peers.  The lockstep run equals the one-host result (= ``simulate()``).

Needs root and iproute2 (``ip``); installs iproute2 with apt-get when root and missing;
skipped with the reason otherwise.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

pytestmark = pytest.mark.graph
ROOT = Path(__file__).resolve().parents[1]


def _ip_available() -> str:
    if os.geteuid() != 0:
        return "not root: creating network namespaces and a veth pair needs root"
    if shutil.which("ip") is None:
        r = subprocess.run("apt-get install -y -q iproute2", shell=True,
                           capture_output=True, text=True, timeout=300)
        if shutil.which("ip") is None:
            return f"iproute2 (ip) missing and could not be installed: {r.stderr[-200:]}"
    return ""


def _sh(*cmd: str) -> None:
    subprocess.run(list(cmd), check=True, capture_output=True, text=True, timeout=30)


@pytest.fixture
def two_namespaces(ros_domain):
    why = _ip_available()
    if why:
        pytest.skip(why)
    tag = f"{os.getpid() % 10000}"
    a, b = f"flv_a{tag}", f"flv_b{tag}"
    va, vb = f"fva{tag}", f"fvb{tag}"
    try:
        _sh("ip", "netns", "add", a)
        _sh("ip", "netns", "add", b)
        _sh("ip", "link", "add", va, "type", "veth", "peer", "name", vb)
        _sh("ip", "link", "set", va, "netns", a)
        _sh("ip", "link", "set", vb, "netns", b)
        for ns, dev, addr in ((a, va, "10.77.0.1/24"), (b, vb, "10.77.0.2/24")):
            _sh("ip", "-n", ns, "addr", "add", addr, "dev", dev)
            _sh("ip", "-n", ns, "link", "set", dev, "up", "multicast", "on")
            _sh("ip", "-n", ns, "link", "set", "lo", "up")
            _sh("ip", "-n", ns, "route", "add", "224.0.0.0/4", "dev", dev)
    except (subprocess.CalledProcessError, OSError) as exc:
        for ns in (a, b):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        pytest.skip(f"cannot create network namespaces here: {exc}")
    yield a, b
    for ns in (a, b):  # deleting the namespaces removes the veth pair too
        subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def test_lockstep_across_two_namespaces_equals_one_host(two_namespaces, tmp_path, ros_domain):
    from flv_ros.core.closed_loop import simulate
    from flv_ros.core.scenario import load_scenario
    from flv_ros.core.vehicle import load_vehicle

    a, b = two_namespaces
    duration, mode = 2.0, "proposed"
    env = dict(os.environ, PYTHONPATH=str(ROOT), ROS_DOMAIN_ID=str(ros_domain),
               ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET", ROS_STATIC_PEERS="10.77.0.1;10.77.0.2",
               FASTDDS_BUILTIN_TRANSPORTS="UDPv4")
    out = tmp_path / "run"
    # the launcher (with its capture) and plant + INS in namespace a; estimator and
    # controller started by it inside namespace b
    cmd = ["ip", "netns", "exec", a, sys.executable, "-m", "flv_ros.tools.cli", "launch",
           "--mode", "lockstep", "--duration", str(duration), "--vibration-control", mode,
           "--out", str(out), "--quiet", "--start-timeout", "60",
           "--node-wrapper", f"estimator=ip netns exec {b}",
           "--node-wrapper", f"controller=ip netns exec {b}"]
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=240)
    assert p.returncode == 0, p.stderr[-3000:]
    ts = np.load(out / "timeseries.npz")
    v = load_vehicle()
    ref = simulate(v, load_scenario(vehicle=v), mode=mode, duration=duration,
                   with_estimator=True)
    n = int(duration * 500)
    for name in ("command", "delta", "ins_rate"):
        key = name if name in ts.files else None
        assert key is not None, ts.files
        assert ts[key].shape[0] == n
        assert np.array_equal(ts[key], getattr(ref, name)), name
