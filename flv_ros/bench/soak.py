"""Soak test of the graph (``scripts/soak``): real time at 500 Hz with the recorder.

Zero drops (a monitor subscribed like ``ros2 topic echo`` and the bag, counted per
topic from the monitor's first tick), resident-memory growth per node < 5 MB and no
growth of open files between 5 s after the graph came up and 5 s before the end.
"""

from __future__ import annotations

import importlib.util
import os
import time
from pathlib import Path

import numpy as np

from flv_ros.bench.graph import RATE, _cpu_s


def _rss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def _fds(pid: int) -> int:
    try:
        return len(os.listdir(f"/proc/{pid}/fd"))
    except OSError:
        return -1


def soak(duration: float, bag_dir: str | None) -> int:
    """Real time at RATE for ``duration`` s with the recorder: drops, RSS and fd growth."""
    import tempfile

    import rclpy

    from flv_ros import wire as m
    from flv_ros.ros.capture import Capture, spin_in_thread
    from flv_ros.tools.launch_cmd import launch

    have_rec = importlib.util.find_spec("flv_ros.ros.recorder_node") is not None
    bag = None
    if have_rec:
        bag = Path(bag_dir) if bag_dir else Path(tempfile.mkdtemp(prefix="flv_soak_")) / "bag"
    rclpy.init(args=["flv-soak"])
    mon = Capture("capture", topics=[m.TOPIC_INS_RATE, m.TOPIC_COMMAND, m.TOPIC_INS_TICK])
    th, stop, _ex = spin_in_thread(mon)
    samples: dict = {}

    def procs(graph) -> dict[str, int]:
        out = {n: p.proc.pid for n, p in graph.procs.items()}
        if "recorder" not in out:  # the recorder runs next to the graph (launch --bag)
            for pid in os.listdir("/proc"):
                if pid.isdigit():
                    try:
                        cmd = Path(f"/proc/{pid}/cmdline").read_bytes()
                    except OSError:
                        continue
                    env_ok = f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '')}".encode()
                    if b"flv_ros.ros.recorder_node" in cmd:
                        try:
                            if env_ok in Path(f"/proc/{pid}/environ").read_bytes():
                                out["recorder"] = int(pid)
                        except OSError:
                            continue
        return out

    def on_up(graph, _cap) -> None:
        time.sleep(5.0)  # warm-up: imports, first allocations, discovery
        pids = procs(graph)
        samples["start"] = {n: (_rss_mb(p), _fds(p)) for n, p in pids.items()}
        c0 = {n: _cpu_s(p) for n, p in pids.items()}
        t0 = time.perf_counter()
        time.sleep(max(0.0, duration - 10.0))
        samples["end"] = {n: (_rss_mb(p), _fds(p)) for n, p in pids.items()}
        dt = time.perf_counter() - t0
        samples["cpu"] = {n: 100.0 * (_cpu_s(p) - c0[n]) / dt for n, p in pids.items()}
        samples["health"] = {k: dict(v) for k, v in mon.health.items()}

    t_start = time.perf_counter()
    res = launch(timing="real-time", duration=duration, echo=False, on_up=on_up,
                 capture=False, bag=str(bag) if bag else None)
    time.sleep(0.5)
    stop.set()
    th.join(2.0)
    n = int(duration * RATE)
    out = {"status": res["status"], "wall_s": round(time.perf_counter() - t_start, 1)}
    for topic in (m.TOPIC_INS_RATE, m.TOPIC_INS_TICK, m.TOPIC_COMMAND):
        # the monitor is not in the plant's start handshake: count from its first tick
        k = np.round(mon.stamps_ns(topic) * RATE / 1e9).astype(np.int64)
        k0 = int(k.min()) if k.size else 0
        out[f"monitor drops {topic} (ticks {k0}..{n - 1})"] = int(
            (n - k0) - len(set(k.tolist()) & set(range(k0, n))))
    plant = mon.health.get("plant", {})
    out["plant late_commands"] = plant.get("late_commands")
    out["plant overruns"] = plant.get("overruns")
    ctrl = mon.health.get("controller", {})
    out["controller watchdog_ticks"] = ctrl.get("watchdog_ticks")
    if bag is not None:
        out["recorder rc"] = res.get("recorder_rc")
        try:
            from flv_ros.bags.reader import read_bag

            data = read_bag(bag)
            for topic in (m.TOPIC_TRUTH, m.TOPIC_INS_RATE, m.TOPIC_COMMAND):
                td = data.topics.get(topic)
                out[f"bag drops {topic}"] = n - (len(td) if td is not None else 0)
        except Exception as exc:  # report, do not hide the other figures
            out["bag read error"] = repr(exc)
    mon.destroy_node()
    rclpy.try_shutdown()
    print(f"soak: real time {RATE:g} Hz, {duration:g} s, recorder "
          f"{'on -> ' + str(bag) if bag else 'not installed'}")
    for k, v in out.items():
        print(f"  {k}: {v}")
    ok = res["status"] == 0 and all(v == 0 for k, v in out.items() if "drops" in k)
    growth_ok = True
    print("  per node: RSS start -> end (MB), growth; open fds start -> end; CPU %")
    for name, (r0, f0) in samples.get("start", {}).items():
        r1, f1 = samples["end"].get(name, (float("nan"), -1))
        g = r1 - r0
        flag = "" if (g < 5.0 and f1 <= f0) else "  <-- FAIL"
        growth_ok &= not flag
        print(f"    {name:10s} {r0:7.1f} -> {r1:7.1f}  {g:+6.2f} MB   fds {f0} -> {f1}   "
              f"CPU {samples['cpu'].get(name, float('nan')):.1f}{flag}")
    ok = ok and growth_ok and bool(samples.get("start"))
    print(f"soak {'PASSED' if ok else 'FAILED'} (zero drops, RSS growth < 5 MB per node, "
          "no growth of open files)")
    return 0 if ok else 1
