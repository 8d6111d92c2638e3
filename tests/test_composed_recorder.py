"""The recorder inside the composed graph (``graph --record``; ``flv-ros launch --compose
--bag``, ``scripts/run``).

Graph (one process each): a composed lockstep run with the in-process recorder is one
process whose bag, scored by ``flv-ros bag metrics``, equals ``flv-ros sim``; every loop
topic holds one message per tick, received (log time) at its tick's sim time in tick
order (the plant's truth, published before its tick's ``/clock``, at the previous
tick's), the loop's final health is in the bag, and the
bus wrote none of the loop's messages to DDS (only ``/clock``, which rclpy's sim-time
subscriptions read there).  A bag path that exists makes the graph exit 2 before tick 0
with one line naming ``bag_path``, the folder left untouched; a write failure mid-run
(file size limit) makes it exit 1 with the recorder's one-line error and a readable bag.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytestmark = pytest.mark.graph
RATE = 500.0
DDS_LINE = re.compile(r"\[graph\] intra-process: (\d+) local deliveries, DDS writes (\{.*\})")


def _bus_line(lines: list[str]) -> tuple[int, dict[str, int]]:
    found = [DDS_LINE.search(x) for x in lines]
    m = [f for f in found if f]
    assert len(m) == 1, "".join(lines[-20:])
    return int(m[0].group(1)), json.loads(m[0].group(2))


def test_in_process_recorder_bag_equals_sim_and_no_loop_message_goes_to_dds(ros_domain,
                                                                          tmp_path):
    from flv_ros.bags.contract import load_contract
    from flv_ros.bags.reader import read_bag
    from flv_ros.core.closed_loop import simulate
    from flv_ros.core.scenario import load_scenario
    from flv_ros.core.vehicle import load_vehicle
    from flv_ros.tools.launch_cmd import launch
    from flv_ros.tools.summary import summarize

    duration, mode = 2.0, "proposed"
    n = int(duration * RATE)
    bag = tmp_path / "bag"
    res = launch(timing="lockstep", duration=duration, vibration_control=mode, echo=False,
                 compose=True, bag=str(bag))
    assert res["status"] == 0, res.get("error")
    assert res["exit_codes"] == {"graph": 0} and "recorder_rc" not in res  # one process
    lines = res["graph"].procs["graph"].lines
    _, writes = _bus_line(lines)
    assert writes == {}, writes  # nothing outside the process reads: nothing crossed DDS

    m = subprocess.run([sys.executable, "-m", "flv_ros.tools.cli", "bag", "metrics", str(bag)],
                       capture_output=True, text=True, timeout=300)
    assert m.returncode == 0, m.stderr[-2000:]
    got = json.loads(m.stdout)
    v = load_vehicle()
    scen = load_scenario(vehicle=v).with_overrides(duration_s=duration)
    ref = summarize(simulate(v, scen, mode=mode, with_estimator=True), scen)
    assert got["duration_s"] == duration and got["mode"] == mode
    for key in ("bending_rms_q_T", "bending_rms_delta", "yaw_bending_rms_q_T"):
        np.testing.assert_allclose(got[key], ref[key], rtol=1e-12, err_msg=key)

    data = read_bag(bag)
    tick_ns = np.arange(n, dtype=np.int64) * round(1e9 / RATE)
    loop = [s.name for s in load_contract() if s.name != "/diagnostics"]
    for topic in loop:
        td = data.topics[topic]
        assert len(td.log_ns) == n, f"{topic}: {len(td.log_ns)} of {n}"
        if topic == "/flv/plant/truth":  # published before its tick's /clock
            np.testing.assert_array_equal(td.log_ns, np.r_[0, tick_ns[:-1]])
            continue
        np.testing.assert_array_equal(td.log_ns, tick_ns, err_msg=topic)  # tick order
        if td.stamp_ns is not None:
            np.testing.assert_array_equal(td.stamp_ns, tick_ns, err_msg=topic)
    info = json.loads(data.custom_data["flv_ros.graph_diagnostics"])
    assert info["plant"]["state"] == "done"  # the loop's final health is in the bag


def _graph(tmp_path: Path, recorder: dict, **kw):
    from flv_ros.ros.bringup import Graph

    return Graph(timing="lockstep", duration_s=kw.pop("duration_s", 2.0), compose=True,
                 recorder=recorder, log_dir=tmp_path / "logs", **kw)


def _wait(graph, timeout: float = 120.0) -> tuple[int, list[str]]:
    proc = graph.procs["graph"].proc
    rc = proc.wait(timeout)
    graph.stop()
    return rc, graph.procs["graph"].lines


def test_existing_bag_path_exits_2_before_tick_0_naming_it(ros_domain, tmp_path):
    from flv_ros.bags.launch_hook import recorder_params

    bag = tmp_path / "exists"
    bag.mkdir()
    graph = _graph(tmp_path, recorder_params(bag_dir=bag))
    graph.start()
    rc, lines = _wait(graph)
    assert rc == 2, "".join(lines[-20:])
    errors = [x for x in lines if "error" in x.lower()]
    assert len(errors) == 1, errors
    assert "bag_path" in errors[0] and str(bag) in errors[0] and "exists" in errors[0]
    assert not any("graph up" in x for x in lines)
    assert list(bag.iterdir()) == []


def test_write_failure_exits_1_with_the_recorders_line(ros_domain, tmp_path):
    import yaml

    from flv_ros.bags.launch_hook import recorder_params

    limit = 400_000  # bytes: the bag outgrows this within the first simulated second
    bag = tmp_path / "bag"
    graph = _graph(tmp_path, recorder_params(bag_dir=bag, extra={"chunk_kb": 64}),
                   duration_s=10.0, env={"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"},
                   wrappers={"graph": ["prlimit", f"--fsize={limit}", "--"]})
    graph.start()
    rc, lines = _wait(graph, 300.0)
    assert rc == 1, "".join(lines[-20:])
    said = [x for x in lines if "[recorder] error" in x]
    assert len(said) == 1 and "File too large" in said[0] and str(bag) in said[0], said
    assert not any("run complete" in x for x in lines)  # the run stopped
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert "File too large" in meta["custom_data"]["flv_ros.write_error"]
    kept = meta["topics_with_message_count"]
    rate = next(t["message_count"] for t in kept if t["topic_metadata"]["name"] == "/flv/ins/rate")
    assert rate > 50
