"""Scenario faults in the live node graph (issue 7): the lockstep graph with faults equals
``simulate()`` with the same faults, sample for sample and counter for counter; the
diagnostics report the same counts; node restarts (lockstep and real time) complete.

Each test runs on its own ROS_DOMAIN_ID with localhost-only discovery (``ros_domain``).
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers_core import scenario_dict, write_yaml

pytest.importorskip("rclpy")

pytestmark = pytest.mark.graph
RATE = 500.0

# every INS and plant fault once, at separate times, in a 3 s run
FAULTS = [
    {"kind": "ins_dropout", "start_s": 0.5, "duration_s": 0.1},       # 50 ticks
    {"kind": "mode_shift", "start_s": 0.8, "duration_s": 1.0, "plane": "pitch", "mode": 2,
     "factor": 1.4},
    {"kind": "ins_nonfinite", "start_s": 1.0, "duration_s": 0.05, "value": "nan"},  # 25
    {"kind": "ins_stuck", "start_s": 1.3, "duration_s": 0.04},        # 20
    {"kind": "ins_noise_burst", "start_s": 1.6, "duration_s": 0.2, "rate_noise_rad_s": 0.01},
    {"kind": "actuator_limit", "start_s": 2.0, "duration_s": 0.5, "limit_rad": 0.001},
    {"kind": "frequency_jump", "start_s": 2.6, "factor": 1.1},
]


def _scenario_file(tmp_path, faults, duration=3.0, latency=1):
    d = scenario_dict()
    d.update(duration_s=duration, settle_s=1.0, faults=faults)
    d["sensor"]["latency_samples"] = latency
    return write_yaml(tmp_path / "faults.yaml", d)


def _run(path, *, timing="lockstep", mode="proposed", duration=None):
    from flv_ros.tools.launch_cmd import launch

    return launch(timing=timing, duration=duration, vibration_control=mode, echo=False,
                  capture=True, scenario=str(path))


def _finish(res):
    import rclpy

    if res.get("capture") is not None:
        res["capture"].destroy_node()
    rclpy.try_shutdown()


def _offline(path, mode="proposed", duration=None):
    from flv_ros.core.closed_loop import simulate
    from flv_ros.core.scenario import load_scenario
    from flv_ros.core.vehicle import load_vehicle

    v = load_vehicle()
    sc = load_scenario(path, vehicle=v)
    return sc, simulate(v, sc, mode=mode, duration=duration, with_estimator=True)


def test_lockstep_with_faults_equals_offline(ros_domain, tmp_path):
    path = _scenario_file(tmp_path, FAULTS)
    sc, ref = _offline(path)
    res = _run(path)
    try:
        assert res["status"] == 0, res.get("error")
        cap = res["capture"]
        got = cap.result(sc, "proposed")
        n = int(3.0 * RATE)
        for name in ("ins_rate", "ins_angle", "command", "delta", "rigid", "g", "g_dot",
                     "truth_omega", "omega_hat", "amplitude", "lock"):
            x, r = getattr(got, name), getattr(ref, name)
            assert x.shape[0] == n, name
            assert np.array_equal(x, r, equal_nan=True), f"{name}: graph != offline"
        # the faults did happen, and the counters are the offline ones
        assert np.isnan(got.ins_rate[250:300]).all()  # dropout: no sample delivered
        rc = ref.counters
        cr = rc["controller_rejected"]
        assert (cr["missing"], cr["nonfinite"]) == (50, 25) and cr["stale"] in (20, 21), cr
        assert rc["estimator_rejected"] == rc["controller_rejected"]
        assert rc["command_clamps"] > 0
        for key in ("command_clamps", "servo_clamps", "controller_rejected",
                    "estimator_rejected", "controller_degraded_ticks"):
            assert got.counters[key] == rc[key], key
        # diagnostics: every node reported, with the counts of the run
        h = cap.health
        assert set(h) >= {"plant", "ins", "estimator", "controller"}
        assert int(h["ins"]["dropouts"]) == 50 and int(h["ins"]["ticks"]) == n
        assert int(h["ins"]["samples"]) == n - 50
        assert int(h["plant"]["command_clamps"]) == rc["command_clamps"]
        assert int(h["controller"]["degraded_ticks"]) == rc["controller_degraded_ticks"] > 40
        assert h["controller"]["degraded"] == "false"  # recovered at the end
        assert int(h["estimator"]["lock_acquired"]) > 0
        for node in ("ins", "estimator", "controller"):
            assert "overruns" in h[node]
            for r in ("shape", "nonfinite", "stale", "future"):
                assert int(h[node].get(f"foreign_{r}", 0)) == 0, (node, r)
                assert int(h[node].get(f"rejected_{r}", 0)) == int(
                    rc.get(f"{node}_rejected", {}).get(r, 0)) or node == "ins", (node, r)
    finally:
        _finish(res)


def test_lockstep_node_restart_rejoins_and_completes(ros_domain, tmp_path):
    """Lockstep: the plant holds the tick while the launcher kills (SIGKILL) and restarts
    the controller (at 1.0 s) and the estimator (at 1.5 s); the run completes with every
    tick.  Asserted: ticks before the first restart equal offline exactly (the restarted
    nodes start from fresh state, so later ticks are not expected to); one command per
    tick, all finite; the plant completed two restart holds; new instances reported."""
    faults = [{"kind": "node_restart", "start_s": 1.0, "node": "controller"},
              {"kind": "node_restart", "start_s": 1.5, "node": "estimator"}]
    path = _scenario_file(tmp_path, faults, duration=2.0, latency=0)
    sc, ref = _offline(path)
    res = _run(path)
    try:
        assert res["status"] == 0, res.get("error")
        graph, cap = res["graph"], res["capture"]
        assert [r["node"] for r in graph.restarted] == ["controller", "estimator"]
        assert all(r["pid"] != r["old_pid"] for r in graph.restarted)
        got = cap.result(sc, "proposed")
        n, k0 = int(2.0 * RATE), int(1.0 * RATE)
        assert got.command.shape[0] == n
        # the plant used one command per tick; the capture (a slower reader) may lose the
        # killed instance's last command still in flight when SIGKILL destroys its writer
        assert int(cap.health["plant"]["commands"]) == n
        lost = np.flatnonzero(~np.isfinite(got.command).all(axis=1))
        assert set(lost.tolist()) <= {k0 - 2, k0 - 1}, lost
        assert len(cap.data["/flv/controller/command"]) == n - lost.size
        kept = np.setdiff1d(np.arange(k0), lost)
        for name in ("command", "delta", "ins_rate", "omega_hat"):
            assert np.array_equal(getattr(got, name)[kept], getattr(ref, name)[kept]), name
        assert int(cap.health["plant"]["restarts"]) == 2
        assert int(cap.health["controller"]["commands"]) == n - k0  # the new instance's
        assert int(cap.health["estimator"]["ticks"]) == n - int(1.5 * RATE)
    finally:
        _finish(res)


def test_real_time_ins_restart_completes(ros_domain, tmp_path):
    """Real time: the INS is killed 1.5 s after the graph came up and restarted; the run
    completes to its last tick, and the INS reporting at the end is the new instance.

    Not asserted here: the controller's fallback during the outage (watchdog ticks, the
    rigid law), its recovery, nor that the new INS delivered before the run ends.  The
    launcher schedules the kill on its own wall clock after it reads the plant's ready
    line, so on a loaded host the kill lands anywhere in the run, and the outage and the
    fade-in may not fit in it
    (the fallback and recovery are held by the lockstep fault test above and by
    ``test_faults_loop``; the watchdog's ticks without a sample by ``test_tick_inputs``)."""
    faults = [{"kind": "node_restart", "start_s": 1.5, "node": "ins"}]
    duration = 8.0
    path = _scenario_file(tmp_path, faults, duration=duration, latency=0)
    res = _run(path, timing="real-time")
    try:
        assert res["status"] == 0, res.get("error")
        assert [r["node"] for r in res["graph"].restarted] == ["ins"]
        cap = res["capture"]
        h = cap.health
        assert int(h["plant"]["tick"]) == int(duration * RATE) - 1
        # the new instance reports at the end: another process, which missed the ticks
        # before it started (how many is the host's: the kill is on the launcher's clock)
        assert h["ins"]["instance"] != cap.health_log["ins"][0]["instance"]
        assert int(h["ins"]["ticks"]) < int(duration * RATE)
    finally:
        _finish(res)
