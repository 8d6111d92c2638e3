"""The composed graph (four nodes, one process) and the launcher's scoring rules.

Fast: the plant's completion record is read back exactly, a capture short of the ticks
run is refused naming both counts, the latency percentiles equal numpy's on the same
pairs, the late-share warning's threshold and wording.  Graph (one process each): the
composed lockstep run equals ``flv-ros sim`` sample for sample; a capture that loses
ticks (injected deterministically into the record the composed process hands back)
makes ``flv-ros launch`` and the main job (``scripts/run``) exit 1 naming captured
against run, writing nothing; a real-time
run with ``--out`` writes the late share and latency percentiles.
"""

from __future__ import annotations

import argparse
import json
import threading
import time

import numpy as np
import pytest

from flv_ros.tools.launch_score import (
    IncompleteRun,
    check_complete,
    latency_ms,
    plant_record,
    timing_summary,
)

RATE = 500.0


def test_plant_record_reads_the_done_line_back():
    counters = {"tick": 2499, "commands": 2500, "late_commands": 7, "overruns": 3}
    line = f"[INFO] [1.0] [plant]: flv_ros: run complete: 2500 ticks, counters {counters}"
    assert plant_record(line) == (2500, counters)
    assert plant_record("") == (-1, {})
    assert plant_record("flv_ros: run complete: x ticks, counters {") == (-1, {})


def test_incomplete_capture_is_refused_naming_both_counts():
    cmd = np.zeros((2500, 2))
    check_complete(2500, cmd, 2500, lockstep=True)  # complete: no error
    with pytest.raises(IncompleteRun, match="922 of 2500 ticks captured"):
        check_complete(922, cmd[:922], 2500, lockstep=True)
    cmd[17] = np.nan
    with pytest.raises(IncompleteRun, match="commands of 2499 of 2500 ticks"):
        check_complete(2500, cmd, 2500, lockstep=True)
    check_complete(2500, cmd, 2500, lockstep=False)  # real time: a late command is no loss
    with pytest.raises(IncompleteRun, match="no record"):
        check_complete(2500, cmd, -1, lockstep=True)


class _FakeCapture:
    def __init__(self, stamps: dict, arrival: dict):
        self._s, self.arrival = stamps, arrival

    def stamps_ns(self, topic):
        return np.asarray(self._s[topic], dtype=np.int64)


def test_latency_is_command_minus_sample_arrival_per_stamp():
    rng = np.random.default_rng(3)
    n = 400
    stamps = np.arange(n) * 2_000_000
    a_rate = np.cumsum(rng.uniform(1.9e-3, 2.1e-3, n))
    lat_s = rng.exponential(0.4e-3, n)
    keep = np.ones(n, bool)
    keep[[5, 77, 300]] = False  # commands never captured
    cmd_stamps = list(stamps[keep]) + [stamps[10]]  # a duplicate later: first one counts
    cmd_arr = list((a_rate + lat_s)[keep]) + [a_rate[10] + 1.0]
    cap = _FakeCapture({"r": stamps, "c": cmd_stamps}, {"r": list(a_rate), "c": cmd_arr})
    lat = latency_ms(cap, "r", "c")
    np.testing.assert_allclose(lat, lat_s[keep] * 1e3, rtol=0, atol=1e-9)
    t = timing_summary({"late_commands": 37, "commands": 1000, "overruns": 4}, 1000, lat)
    assert t["late_share"] == 37 / 1000 and t["overruns"] == 4
    assert t["latency_ms_p99"] == pytest.approx(np.percentile(lat_s[keep] * 1e3, 99), abs=1e-9)
    assert t["latency_ms_p99_9"] == pytest.approx(np.percentile(lat_s[keep] * 1e3, 99.9),
                                                  abs=1e-9)
    assert t["latency_ms_max"] == pytest.approx(lat_s[keep].max() * 1e3, abs=1e-9)


def test_late_warning_threshold_and_remedy():
    pytest.importorskip("rclpy")
    from flv_ros.ros.graph_node import late_warning

    assert late_warning(10, 1000, 0, 500.0, False) is None  # 1 %: not more than 1 %
    text = late_warning(120, 1000, 15, 500.0, False)
    assert text.startswith("12.0 % of commands late for their tick (120 of 1000, 15 timer")
    assert "cannot hold 500 Hz with 4 processes; use the composed graph" in text
    assert "run under SCHED_FIFO (rt_priority, --rt-priority 20)" in text
    text = late_warning(120, 1000, 15, 500.0, True)
    assert "even with the nodes composed" in text and "lower rate_hz" in text
    assert "SCHED_FIFO" not in late_warning(120, 1000, 15, 500.0, False, rt_priority=20)
    assert late_warning(0, 0, 0, 500.0, False) is None


def test_compose_refuses_node_restart_faults_before_starting(tmp_path):
    import subprocess
    import sys

    from tests.helpers_core import scenario_dict, write_yaml

    d = scenario_dict()
    d.update(duration_s=3.0, settle_s=1.0, faults=[{"kind": "node_restart", "start_s": 1.0,
                                      "node": "controller"}])
    path = write_yaml(tmp_path / "restart.yaml", d)
    p = subprocess.run([sys.executable, "-m", "flv_ros.tools.cli", "launch", "--compose",
                        "--scenario", str(path), "--quiet"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert "--compose" in p.stderr and "4-process graph" in p.stderr, p.stderr
    assert "graph up" not in p.stderr


# ------------------------------------------------------------------ graph runs
def _ns(**kw) -> argparse.Namespace:
    base = dict(params=None, mode="lockstep", duration=1.0, vibration_control="none",
                out=None, vehicle=None, scenario=None, rate=None, start_timeout=60.0,
                quiet=True, bag=None, compose=True, node_wrapper=[])
    base.update(kw)
    return argparse.Namespace(**base)


@pytest.mark.graph
def test_composed_lockstep_equals_offline(ros_domain):
    pytest.importorskip("rclpy")
    import rclpy

    from flv_ros.core.closed_loop import simulate
    from flv_ros.core.controller import VIBRATION_MODES
    from flv_ros.core.scenario import load_scenario
    from flv_ros.core.vehicle import load_vehicle
    from flv_ros.tools.launch_cmd import launch

    mode = "proposed" if "proposed" in VIBRATION_MODES else "none"
    duration = 3.0
    res = launch(timing="lockstep", duration=duration, vibration_control=mode, echo=False,
                 capture=True, compose=True)
    try:
        assert res["status"] == 0, res.get("error")
        assert list(res["exit_codes"]) == ["graph"]  # one process
        v = load_vehicle()
        scen = load_scenario(vehicle=v)
        a = res["capture"].result(scen, mode)
    finally:
        if res.get("capture") is not None:
            res["capture"].destroy_node()
        rclpy.try_shutdown()
    ref = simulate(v, scen, mode=mode, duration=duration, with_estimator=True)
    n = int(duration * RATE)
    for name in ("ins_rate", "ins_angle", "command", "delta", "rigid", "g", "g_dot",
                 "truth_omega", "omega_hat", "amplitude", "lock"):
        x, r = getattr(a, name), getattr(ref, name)
        assert x.shape[0] == n, f"{name}: {x.shape[0]} of {n} ticks"
        assert np.array_equal(x, r), f"{name}: composed != offline (max {np.max(np.abs(x - r))})"
    if mode == "proposed":
        assert np.array_equal(a.omega_used, ref.omega_used, equal_nan=True)


@pytest.mark.graph
def test_composed_outside_reader_sees_every_message_and_nothing_is_counted_foreign(ros_domain):
    """The in-process bus writes to DDS for a reader outside the process (a monitor here,
    as ``ros2 topic echo``, in the start handshake): it gets every tick, equal to
    ``flv-ros sim``, and the loop nodes' own DDS copies are dropped, not counted foreign."""
    pytest.importorskip("rclpy")
    import rclpy

    from flv_ros import wire as m
    from flv_ros.core.closed_loop import simulate
    from flv_ros.core.scenario import load_scenario
    from flv_ros.core.vehicle import load_vehicle
    from flv_ros.ros.bringup import Graph
    from flv_ros.ros.capture import Capture, spin_in_thread

    duration = 2.0
    rclpy.init(args=["test-monitor"])
    mon = Capture("monitor", topics=[m.TOPIC_INS_RATE, m.TOPIC_COMMAND])
    th, stop, _ex = spin_in_thread(mon)
    try:
        # the monitor is in the plant's start handshake: it must see every tick
        graph = Graph(timing="lockstep", duration_s=duration, vibration_control="proposed",
                      wait_for_extra=["monitor"], compose=True)
        graph.start()
        try:
            graph.wait_up(60.0)
            assert graph.wait_done(None, stop=threading.Event())
        finally:
            codes = graph.stop()
        assert codes == {"graph": 0}, codes
        t_end = time.monotonic() + 2.0  # the nodes' final /diagnostics reports
        while time.monotonic() < t_end and len(mon.health) < 5:
            time.sleep(0.05)
        health = {k: dict(v) for k, v in mon.health.items()}
        got = {t: (mon.stamps_ns(t), mon.pairs(t)) for t in (m.TOPIC_INS_RATE, m.TOPIC_COMMAND)}
    finally:
        stop.set()
        th.join(2.0)
        mon.destroy_node()
        rclpy.try_shutdown()
    n = int(duration * RATE)
    v = load_vehicle()
    ref = simulate(v, load_scenario(vehicle=v), mode="proposed", duration=duration)
    for topic in (m.TOPIC_INS_RATE, m.TOPIC_COMMAND):
        ticks = np.array([m.stamp_ns_to_tick(int(x), RATE) for x in got[topic][0]])
        assert ticks.size == n, f"{topic}: {ticks.size} messages of {n}"
        assert np.array_equal(ticks, np.arange(ticks[0], ticks[0] + n)), topic
    # a command is stamped with the tick it answers: equal to the offline loop's
    assert np.array_equal(got[m.TOPIC_COMMAND][1], ref.command)
    assert health, "no /diagnostics report seen"
    for node, vals in health.items():
        bad = {k: x for k, x in vals.items()
               if (k.startswith("foreign_") or k.startswith("rejected_")) and x not in ("0",)}
        assert not bad, f"{node}: {bad}"


@pytest.mark.graph
def test_capture_losing_ticks_fails_the_launch(ros_domain, tmp_path, monkeypatch, capsys):
    pytest.importorskip("rclpy")
    from flv_ros import wire as m
    from flv_ros.tools import launch_cmd

    real = launch_cmd._load_capture

    def lossy(path):  # the record handed back loses truth ticks 100..109
        cap = real(path)
        cap.data[m.TOPIC_TRUTH] = [r for r in cap.data[m.TOPIC_TRUTH]
                                   if not 100 <= int(r[1]) < 110]
        return cap

    monkeypatch.setattr(launch_cmd, "_load_capture", lossy)
    out = tmp_path / "run"
    rc = launch_cmd.run(_ns(out=str(out)))
    err = capsys.readouterr().err
    assert rc == 1
    assert "capture incomplete: 100 of 500 ticks captured" in err, err
    assert not (out / "summary.json").exists()
    # the main job (scripts/run, composed by default) follows the same rule
    from flv_ros.tools import main_job

    job = tmp_path / "job"
    rc = main_job.main(["--mode", "none", "--duration", "1", "--no-bag", "--out", str(job)])
    err = capsys.readouterr().err
    assert rc == 1 and "capture incomplete: 100 of 500 ticks captured" in err, err
    assert not (job / "summary.json").exists()


@pytest.mark.graph
def test_real_time_out_writes_late_share_and_latency(ros_domain, tmp_path):
    pytest.importorskip("rclpy")
    from flv_ros.tools import launch_cmd

    out = tmp_path / "rt"
    assert launch_cmd.run(_ns(mode="real-time", duration=3.0, out=str(out))) == 0
    s = json.loads((out / "summary.json").read_text())
    g = s["graph"]
    assert g["timing"] == "real-time" and g["processes"] == 1
    assert g["ticks"] == g["ticks_captured"] == 1500
    assert g["late_share"] == g["late_commands"] / 1500
    assert 0.0 <= g["late_share"] <= 1.0 and g["overruns"] >= 0
    assert 1400 <= g["latency_samples"] <= 1500
    p = [g[k] for k in ("latency_ms_p50", "latency_ms_p90", "latency_ms_p99", "latency_ms_max")]
    assert 0.0 < p[0] <= p[1] <= p[2] <= p[3] < 1000.0, p
    assert s["stable"] is True and s["duration_s"] == 3.0
