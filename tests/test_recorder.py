"""Recorder node: no message lost at 500 Hz, metadata on SIGINT/SIGTERM, QoS and hashes,
run info, refusal of bad output paths, and the second (mcap) reader."""

from __future__ import annotations

import contextlib
import json
import signal
import sys
import time
from pathlib import Path

import pytest
import yaml

from flv_ros.bags import types
from flv_ros.testing import ros_procs as T

pytestmark = pytest.mark.graph


def _record(tmp_path: Path, *, extra: int, duration: float, storage: str = "mcap",
            sig: int = signal.SIGINT, params: dict | None = None):
    dom = T.new_domain_id()
    env = T.ros_env(dom)
    bag = tmp_path / "bag"
    log = tmp_path / "recorder.log"
    rec = T.start_recorder(bag, env=env, params={"storage": storage, "record_all": True,
                                                 **(params or {})}, log=log)
    try:
        assert T.wait_for_log(log, "recording", 30), log.read_text()
        report = T.run_synthetic(env=env, duration=duration, extra=extra)
    finally:
        rc = T.stop(rec, sig)
    return bag, report, rc, log.read_text()


def _rosbags_counts(bag: Path) -> dict:
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as r:
        return {c.topic: (c.msgtype, c.msgcount, c.digest, c.ext.offered_qos_profiles)
                for c in r.connections}


def test_no_message_lost_at_500hz_on_17_topics_and_second_reader(tmp_path):
    # /clock + 2 fixed + 14 extra topics, all at 500 Hz for 4 s
    bag, report, rc, log = _record(tmp_path, extra=14, duration=4.0)
    assert rc == 0, log
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    counts = _rosbags_counts(bag)
    for topic, n in report["counts"].items():
        assert counts[topic][1] == n, f"{topic}: recorded {counts[topic][1]} of {n}"
        msgtype, _, digest, qos = counts[topic]
        assert digest == types.definition(msgtype)[1]  # the publisher's RIHS01 = typestore's
        assert qos and qos[0].reliability.name == "RELIABLE"
    # the second reader, independent of rosbags
    mc = T.mcap_summary(bag / "bag.mcap")
    for topic, n in report["counts"].items():
        assert mc[topic]["count"] == n
        assert mc[topic]["increasing"], topic
        assert mc[topic]["type"] == counts[topic][0]
        assert mc[topic]["metadata"]["topic_type_hash"].startswith("RIHS01_")
    assert mc["/flv/ins/rate"]["type"] == "geometry_msgs/msg/Vector3Stamped"
    assert mc["/clock"]["type"] == "rosgraph_msgs/msg/Clock"
    # the bag explains itself
    info = json.loads(meta["custom_data"]["flv_ros.recorder"])
    assert info["bag_path"] == str(bag)
    assert "duration_s" in meta["custom_data"]["flv_ros.scenario_yaml"]
    assert mc["/flv/recorder/run_info"]["count"] == 1


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_sigterm_finishes_the_bag_and_values_survive(tmp_path, storage):
    bag, report, rc, log = _record(tmp_path, extra=0, duration=1.0, storage=storage,
                                   sig=signal.SIGTERM, params={"timing": "lockstep"})
    assert rc == 0, log
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == storage
    from flv_ros.bags.reader import read_bag
    from flv_ros.testing.synthetic import values

    data = read_bag(bag)
    rate = data.topics["/flv/ins/rate"]
    assert len(rate.log_ns) == report["counts"]["/flv/ins/rate"]
    for k in (0, 7, len(rate.log_ns) - 1):
        assert rate.fields["vector.y"][k] == values(k)[0]
        assert rate.stamp_ns[k] == round(k * 1e9 / 500.0)
    # lockstep: the node clock is sim time from /clock, log times are tick times (<= stamp)
    assert rate.log_ns.max() <= rate.stamp_ns.max()


def _refused(tmp_path: Path, bag: Path, params: dict | None = None) -> tuple[int, str]:
    env = T.ros_env(T.new_domain_id())
    rec = T.start_recorder(bag, env=env, params=params)
    _, err = rec.communicate(timeout=60)
    return rec.returncode, err


def test_existing_output_is_refused_before_the_run(tmp_path):
    bag = tmp_path / "exists"
    bag.mkdir()
    rc, err = _refused(tmp_path, bag)
    assert rc == 2
    assert "already exists" in err and str(bag) in err
    assert list(bag.iterdir()) == []


def test_unwritable_output_is_refused(tmp_path):
    rc, err = _refused(tmp_path, Path("/proc/flv_ros_bag"))
    assert rc == 2 and "cannot write" in err


def test_full_disk_is_refused(tmp_path):
    bag = tmp_path / "bag"
    rc, err = _refused(tmp_path, bag, {"min_free_mb": 1.0e9})
    assert rc == 2 and "MB free" in err and "min_free_mb" in err
    assert not bag.exists()


def test_write_failure_midrun_stops_loudly_and_keeps_a_readable_bag(tmp_path):
    import resource

    limit = 600_000  # bytes: the mcap file outgrows this after ~1 s at 6 topics x 500 Hz

    def small_files() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    env = T.ros_env(T.new_domain_id())
    bag = tmp_path / "bag"
    log = tmp_path / "recorder.log"
    rec = T.start_recorder(bag, env=env, params={"chunk_kb": 64, "record_all": True},
                           preexec_fn=small_files, log=log)
    assert T.wait_for_log(log, "recording", 30)
    from flv_ros.testing.ros_procs import run_synthetic

    with contextlib.suppress(RuntimeError):  # the publisher may outlive its subscriber
        run_synthetic(env=env, duration=3.0, extra=3)
    rc = rec.wait(30)
    text = log.read_text()
    assert rc == 1, text
    assert "failed" in text and "File too large" in text
    # what was written is readable by both readers, and the error is in the metadata
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert "File too large" in meta["custom_data"]["flv_ros.write_error"]
    counts = _rosbags_counts(bag)
    assert counts["/flv/ins/rate"][1] > 100
    mc = T.mcap_summary(bag / "bag.mcap")
    assert mc["/flv/ins/rate"]["count"] == counts["/flv/ins/rate"][1]


def test_graph_is_told_of_a_write_failure(tmp_path):
    """/diagnostics carries the recorder's ERROR status before it exits."""
    import resource

    code = (
        "import rclpy, sys, time\n"
        "from diagnostic_msgs.msg import DiagnosticArray\n"
        "rclpy.init(); n = rclpy.create_node('listener'); seen = []\n"
        "n.create_subscription(DiagnosticArray, '/diagnostics', lambda m: seen.extend("
        "s for s in m.status if s.name == 'flv_ros: recorder' and s.level == b'\\x02'), 100)\n"
        "print('READY', flush=True)\n"
        "t = time.monotonic()\n"
        "while not seen and time.monotonic() - t < 40: rclpy.spin_once(n, timeout_sec=0.1)\n"
        "print(seen[0].message if seen else 'NONE', flush=True)\n"
    )
    import subprocess

    env = T.ros_env(T.new_domain_id())
    listener = subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                                text=True)
    bag = tmp_path / "bag"
    log = tmp_path / "recorder.log"
    rec = T.start_recorder(
        bag, env=env, params={"chunk_kb": 16, "record_all": True}, log=log,
        preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000)))
    assert T.wait_for_log(log, "recording", 30)
    assert listener.stdout.readline().strip() == "READY"  # its subscription exists
    time.sleep(1.0)  # and discovery has matched it with the recorder (loaded CI machines)
    with contextlib.suppress(RuntimeError):
        T.run_synthetic(env=env, duration=2.0, extra=2)
    assert rec.wait(30) == 1
    out, _ = listener.communicate(timeout=60)
    assert "write failed" in out
