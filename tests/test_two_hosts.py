"""The graph split across two hosts (issue 7 item 5): plant + INS in one network
namespace, estimator + controller in another, joined by a veth pair; FastDDS over UDPv4
only (shared memory would cross namespaces on one kernel, real hosts have none) with
static unicast peers.  The lockstep run equals the one-host result (= ``simulate()``).

Needs root and iproute2 (``ip``); installs iproute2 with apt-get when root and missing;
skipped with the reason otherwise.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.helpers_netns import namespace_pair_or_skip

pytest.importorskip("rclpy")

pytestmark = pytest.mark.graph
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def two_namespaces(ros_domain):
    yield from namespace_pair_or_skip("flv", "10.77.0")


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
