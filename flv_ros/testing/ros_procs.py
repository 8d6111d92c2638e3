"""Helpers for the recorder/bag/replay tests and benchmarks: isolated ROS processes.

Every process started here gets its own ``ROS_DOMAIN_ID``, localhost-only discovery and
``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``.  With localhost-only discovery rmw_fastrtps still
opens shared-memory ports, so a process a test kills can leave Fast DDS files in
``/dev/shm``: the graph tests remove them after each test (``tests/conftest.py``).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Mapping
from pathlib import Path

from flv_ros.ros.record_run import new_domain_id, ros_env  # noqa: F401 - re-exported

ROOT = Path(__file__).resolve().parents[2]
def ros_args(params: Mapping[str, object]) -> list[str]:
    """``--ros-args -p name:=value ...`` of a parameter mapping."""
    out = ["--ros-args"]
    for k, v in params.items():
        if isinstance(v, bool):
            v = "true" if v else "false"
        out += ["-p", f"{k}:={v}"]
    return out


def start_recorder(bag: str | Path, *, env: Mapping[str, str], params: Mapping[str, object]
                   | None = None, preexec_fn=None, log: Path | None = None) -> subprocess.Popen:
    """Start ``recorder`` as its own process (stderr to ``log`` or a pipe)."""
    p = {"bag_path": str(bag), **(params or {})}
    cmd = [sys.executable, "-m", "flv_ros.ros.recorder_node", *ros_args(p)]
    err = open(log, "w") if log else subprocess.PIPE  # noqa: SIM115 - owned by the process
    return subprocess.Popen(cmd, env=dict(env), stdout=subprocess.DEVNULL, stderr=err,
                            text=True, preexec_fn=preexec_fn, cwd=ROOT)


def run_synthetic(*, env: Mapping[str, str], rate: float = 500.0, duration: float = 2.0,
                  extra: int = 0, depth: int = 1000, burst: bool = False,
                  timeout: float = 120.0) -> dict:
    """Run the synthetic publisher to completion; its JSON report."""
    cmd = [sys.executable, "-m", "flv_ros.testing.synthetic", "--rate", str(rate), "--duration",
           str(duration), "--extra", str(extra), "--depth", str(depth)]
    if burst:
        cmd.append("--burst")
    out = subprocess.run(cmd, env=dict(env), capture_output=True, text=True, timeout=timeout,
                         cwd=ROOT)
    if out.returncode != 0:
        raise RuntimeError(f"synthetic publisher failed ({out.returncode}): {out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def wait_for_log(proc_log: Path, text: str, timeout: float = 30.0) -> bool:
    """Wait until ``text`` appears in a log file."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if proc_log.exists() and text in proc_log.read_text(errors="replace"):
            return True
        time.sleep(0.05)
    return False


def stop(proc: subprocess.Popen, sig: int = signal.SIGINT, timeout: float = 30.0) -> int:
    """Send ``sig`` and wait; kill on timeout.  Returns the exit status."""
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait(5)


def mcap_summary(mcap_path: str | Path) -> dict:
    """Second reader (``mcap`` + ``mcap_ros2``, independent of rosbags): per topic the
    schema name, message count, whether log times never decrease, and the decoded count.
    """
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    topics: dict[str, dict] = {}
    with open(mcap_path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for ch in summary.channels.values():
            topics[ch.topic] = {"type": summary.schemas[ch.schema_id].name, "count": 0,
                                "increasing": True, "last": -1,
                                "metadata": dict(ch.metadata)}
        for _schema, ch, msg, _decoded in reader.iter_decoded_messages(log_time_order=False):
            t = topics[ch.topic]
            t["count"] += 1
            if msg.log_time < t["last"]:
                t["increasing"] = False
            t["last"] = msg.log_time
    return topics
