"""Graph speed: real time at 500 Hz (drops, latency, CPU per node) and lockstep ticks/s.

    scripts/bench graph [-- --duration 60 --lockstep-duration 10]

1. Real time, all four nodes as processes at ``rate_hz`` for ``--duration`` s: a
   monitor in this process subscribes to ``/flv/ins/rate`` and ``/flv/controller/command``
   like ``ros2 topic echo``; drops = ticks missing on either topic (and the nodes' own
   counters); sensor-to-command latency = arrival of the command minus arrival of the INS
   sample it answers (same stamp), both in the monitor's clock; CPU per node from
   /proc (utime + stime over the window, % of one core); commands that missed their tick.
2. Lockstep across processes: ticks per second of the graph (mode ``proposed`` when
   registered) next to a bare-message loop of the same shape (four processes, the same
   message types, counts and QoS per tick, the INS tick marker included, no numerics)
   measured in the same run, as a
   ratio (target >= 0.7) and as a multiple of real time (target >= 2).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

RATE = 500.0
CLK_TCK = os.sysconf("SC_CLK_TCK")


def _cpu_s(pid: int) -> float:
    try:
        f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(f[11]) + int(f[12])) / CLK_TCK
    except (OSError, IndexError):
        return float("nan")


def real_time(duration: float) -> dict:
    import rclpy

    from flv_ros import wire as m
    from flv_ros.ros.capture import Capture, spin_in_thread
    from flv_ros.tools.launch_cmd import launch

    rclpy.init(args=["flv-bench-graph"])
    mon = Capture("capture", topics=[m.TOPIC_INS_RATE, m.TOPIC_COMMAND])
    th, stop, _ex = spin_in_thread(mon)
    window: dict = {}

    def on_up(graph, _cap) -> None:
        time.sleep(1.0)
        pids = {n: p.proc.pid for n, p in graph.procs.items()}
        c0 = {n: _cpu_s(pid) for n, pid in pids.items()}
        t0 = time.perf_counter()
        time.sleep(duration)
        c1 = {n: _cpu_s(pid) for n, pid in pids.items()}
        dt = time.perf_counter() - t0
        window["cpu"] = {n: 100.0 * (c1[n] - c0[n]) / dt for n in pids}
        window["health"] = {k: dict(v) for k, v in mon.health.items()}

    res = launch(timing="real-time", duration=duration + 2.0, echo=False, on_up=on_up,
                 capture=False)
    time.sleep(0.2)
    stop.set()
    th.join(2.0)
    rates = {s: t for s, t in zip(mon.stamps_ns(m.TOPIC_INS_RATE), mon.arrival[m.TOPIC_INS_RATE],
                                  strict=True)}
    cmds = dict(zip(mon.stamps_ns(m.TOPIC_COMMAND), mon.arrival[m.TOPIC_COMMAND], strict=True))
    # the monitor is not in the plant's start handshake, so each of its subscriptions
    # starts at its own tick: count from the first tick both topics were seen at
    first = max(min(rates, default=0), min(cmds, default=0))
    last = min(max(rates, default=-1), max(cmds, default=-1))
    common = sorted(s for s in set(rates) & set(cmds) if first <= s <= last)
    lat = np.array([cmds[s] - rates[s] for s in common]) * 1e3
    expected = m.stamp_ns_to_tick(last, RATE) - m.stamp_ns_to_tick(first, RATE) + 1 \
        if rates and cmds else 0
    drops = expected - len(common)
    mon.destroy_node()
    rclpy.try_shutdown()
    plant = window.get("health", {}).get("plant", {})
    return {"status": res["status"], "drops": int(drops), "samples": len(rates),
            "latency_ms_median": float(np.median(lat)) if lat.size else float("nan"),
            "latency_ms_p99": float(np.percentile(lat, 99)) if lat.size else float("nan"),
            "cpu_percent": window.get("cpu", {}), "late_commands": plant.get("late_commands"),
            "overruns": plant.get("overruns"), "ticks": plant.get("tick")}


def lockstep_graph(duration: float, mode: str) -> tuple[float, dict[str, float]]:
    """(ticks/s, CPU per node per tick in us) of a lockstep run: the CPU is read from
    /proc from the moment the graph is up until each node process exits."""
    import threading

    from flv_ros.tools.launch_cmd import launch

    cpu: dict[str, dict[str, float]] = {}

    def on_up(graph, _cap) -> None:
        pids = {n: p.proc.pid for n, p in graph.procs.items()}
        cpu["start"] = {n: _cpu_s(p) for n, p in pids.items()}
        cpu["end"] = dict(cpu["start"])

        def poll() -> None:
            while True:
                alive = False
                for n, p in pids.items():
                    c = _cpu_s(p)
                    if c == c:  # not NaN: the process is still there
                        cpu["end"][n], alive = c, True
                if not alive:
                    return
                time.sleep(0.02)

        threading.Thread(target=poll, daemon=True).start()

    res = launch(timing="lockstep", duration=duration, vibration_control=mode, echo=False,
                 on_up=on_up)
    if res["status"] != 0:
        raise RuntimeError(res.get("error"))
    time.sleep(0.1)
    n = duration * RATE
    per_tick = {k: 1e6 * (cpu["end"][k] - v) / n for k, v in cpu.get("start", {}).items()}
    return duration * RATE / res["run_wall_s"], per_tick


# ------------------------------------------------------------------ the bare loop
def bare_node(name: str, n_ticks: int) -> int:
    """One node of the bare loop: same topics, types, counts and QoS; no numerics."""
    import rclpy
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.node import Node
    from rclpy.task import Future
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64MultiArray

    from flv_ros import wire as m
    from flv_ros.ros import messages as msgs
    from flv_ros.ros.qos import clock_qos, loop_qos
    from flv_ros.ros.runner import make_executor

    rclpy.init()
    node = Node(f"bare_{name}")
    q = loop_qos(1000)
    state = {"k": 0, "done": False}
    truth = Float64MultiArray(data=[0.0] * (m.TRUTH_OFFSET + 2 * m.NF_TRUTH))
    est = Float64MultiArray(data=[0.0] * (m.ESTIMATE_OFFSET + 2 * m.NF_ESTIMATE))

    def v3(k: int) -> Vector3Stamped:
        return msgs.planes_stamped(msgs.time_msg(m.tick_to_stamp_ns(k, RATE)), (0.0, 0.0))

    if name == "plant":
        p_truth = node.create_publisher(Float64MultiArray, m.TOPIC_TRUTH, q)
        p_clock = node.create_publisher(Clock, m.TOPIC_CLOCK, clock_qos())
        p_defl = node.create_publisher(Vector3Stamped, m.TOPIC_DEFLECTION, q)

        def tick(k: int) -> None:
            truth.data[1] = float(k)
            p_truth.publish(truth)
            p_clock.publish(msgs.clock_msg(m.tick_to_stamp_ns(k, RATE)))
            p_defl.publish(v3(k))

        def on_cmd(_msg) -> None:
            state["k"] += 1
            if state["k"] >= n_ticks:
                state["t1"] = time.perf_counter()
                state["done"] = True
                state["future"].set_result(True)
            else:
                tick(state["k"])

        sub = node.create_subscription(Vector3Stamped, m.TOPIC_COMMAND, on_cmd, q)
    elif name == "ins":
        p_rate = node.create_publisher(Vector3Stamped, m.TOPIC_INS_RATE, q)
        p_angle = node.create_publisher(Vector3Stamped, m.TOPIC_INS_ANGLE, q)
        p_tick = node.create_publisher(Vector3Stamped, m.TOPIC_INS_TICK, q)

        def on_truth(msg) -> None:
            k = int(msg.data[1])
            p_rate.publish(v3(k))
            p_angle.publish(v3(k))
            p_tick.publish(v3(k))

        sub = node.create_subscription(Float64MultiArray, m.TOPIC_TRUTH, on_truth, q)
    elif name == "estimator":
        p_est = node.create_publisher(Float64MultiArray, m.TOPIC_ESTIMATE, q)

        def on_tick(msg) -> None:
            est.data[1] = float(m.stamp_ns_to_tick(m.stamp_ns(msg), RATE))
            p_est.publish(est)

        sub = [node.create_subscription(Vector3Stamped, m.TOPIC_INS_RATE, lambda _m: None, q),
               node.create_subscription(Vector3Stamped, m.TOPIC_INS_TICK, on_tick, q)]
    else:
        p_cmd = node.create_publisher(Vector3Stamped, m.TOPIC_COMMAND, q)

        def key(msg) -> int:
            return m.stamp_ns_to_tick(m.stamp_ns(msg), RATE)

        held: dict[int, list] = {}  # tick -> its messages so far; all four: the command

        def join(tick):  # a subscription callback adding to its tick
            def put(msg) -> None:
                items = held.setdefault(tick(msg), [])
                items.append(msg)
                if len(items) == 4:  # answer with a sample message, as the controller
                    del held[tick(msg)]
                    p_cmd.publish(next(x for x in items if isinstance(x, Vector3Stamped)))
            return put

        sub = [node.create_subscription(Vector3Stamped, m.TOPIC_INS_RATE, join(key), q),
               node.create_subscription(Vector3Stamped, m.TOPIC_INS_ANGLE, join(key), q),
               node.create_subscription(Vector3Stamped, m.TOPIC_INS_TICK, join(key), q),
               node.create_subscription(Float64MultiArray, m.TOPIC_ESTIMATE,
                                        join(m.array_tick), q)]
    if name != "plant":  # the others mimic use_sim_time's /clock subscription
        node.create_subscription(Clock, m.TOPIC_CLOCK, lambda _m: None, 1)
    ex = make_executor("events")
    ex.add_node(node)
    if name == "plant":
        t_end = time.monotonic() + 60
        while time.monotonic() < t_end:  # every loop edge matched
            ex.spin_once(timeout_sec=0.05)
            counts = [node.count_subscribers(t) for t in (m.TOPIC_TRUTH, m.TOPIC_INS_RATE,
                                                           m.TOPIC_INS_ANGLE, m.TOPIC_ESTIMATE,
                                                           m.TOPIC_COMMAND, m.TOPIC_INS_TICK)]
            if (p_truth.get_subscription_count() >= 1 and sub.get_publisher_count() >= 1
                    and counts[1] >= 2 and counts[5] >= 2 and min(counts) >= 1):
                break
        time.sleep(1.0)
        done = Future()
        state["future"] = done
        t0 = time.perf_counter()
        tick(0)
        while not state["done"]:  # as run_node spins the graph's nodes
            ex.spin_until_future_complete(done, timeout_sec=0.05)
        print(f"bare ticks/s {n_ticks / (state['t1'] - t0):.1f}", flush=True)
    else:
        try:
            never = Future()
            while rclpy.ok():
                ex.spin_until_future_complete(never, timeout_sec=0.05)
        except Exception:
            pass
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def bare_loop(n_ticks: int) -> float:
    from flv_ros.ros.bringup import clean_shm, shm_files

    before = shm_files()
    cmd = [sys.executable, "-m", "flv_ros.bench.graph", "--bare-node"]
    others = [subprocess.Popen(cmd + [n, str(n_ticks)], stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
              for n in ("controller", "estimator", "ins")]
    try:
        out = subprocess.run(cmd + ["plant", str(n_ticks)], capture_output=True, text=True,
                             timeout=300).stdout
    finally:
        for p in others:
            p.send_signal(2)
        for p in others:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
        clean_shm(before)
    return float(out.split("bare ticks/s")[1].split()[0])


# ------------------------------------------------------------------ soak (scripts/soak)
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="scripts/bench graph", description=__doc__)
    parser.add_argument("--duration", type=float, default=60.0, help="real-time window, s")
    parser.add_argument("--lockstep-duration", type=float, default=10.0,
                        help="simulated seconds of the lockstep runs")
    parser.add_argument("--bare-node", nargs=2, metavar=("NAME", "TICKS"), help=argparse.SUPPRESS)
    parser.add_argument("--soak", type=float, default=None, metavar="S",
                        help="soak test instead: real time for S s with the recorder")
    parser.add_argument("--bag", default=None, help="soak: bag folder (default: a temp dir)")
    args = parser.parse_args(argv)
    if args.soak:
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        return soak(args.soak, args.bag)
    if args.bare_node:
        return bare_node(args.bare_node[0], int(args.bare_node[1]))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from flv_ros.core.controller import VIBRATION_MODES

    mode = "proposed" if "proposed" in VIBRATION_MODES else "none"
    rt = real_time(args.duration)
    print(f"real time {RATE:g} Hz, {args.duration:g} s, 4 node processes: drops {rt['drops']} "
          f"({rt['samples']} samples seen), plant ticks {rt['ticks']}, commands late for their "
          f"tick {rt['late_commands']}, timer overruns {rt['overruns']}")
    print(f"  sensor-to-command latency: median {rt['latency_ms_median']:.3f} ms, "
          f"p99 {rt['latency_ms_p99']:.3f} ms (target p99 <= 3 ms)")
    print("  CPU per node (% of one core): " + ", ".join(
        f"{n} {c:.1f}" for n, c in rt["cpu_percent"].items()))
    n = int(args.lockstep_duration * RATE)
    bare = bare_loop(n)
    graph, cpu_tick = lockstep_graph(args.lockstep_duration, mode)
    print(f"lockstep across processes ({mode}): {graph:.0f} ticks/s; bare loop of the same "
          f"shape {bare:.0f} ticks/s; ratio {graph / bare:.2f} (target >= 0.70); "
          f"{graph / RATE:.2f}x real time (target >= 2)")
    print("  lockstep CPU per tick (us, incl. shutdown): " + ", ".join(
        f"{n} {c:.0f}" for n, c in cpu_tick.items()) + f"; total {sum(cpu_tick.values()):.0f}")
    return 0 if rt["status"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())

