"""Graph speed: real time at 500 Hz (drops, latency, CPU per node) and lockstep ticks/s,
each for the four node processes and for the composed graph (one process) in one run.

    scripts/bench graph [-- --duration 60 --lockstep-duration 10]

1. Real time, the four nodes as processes, then composed, at ``rate_hz`` for
   ``--duration`` s each, with the normal scheduler and again under SCHED_FIFO at
   ``--rt-priority`` (the nodes' ``rt_priority``, the monitor's thread too; skipped, saying
   why, where the kernel refuses it): a monitor in this process subscribes to ``/flv/ins/rate`` and
   ``/flv/controller/command`` like ``ros2 topic echo``; drops = ticks missing on either
   topic (and the nodes' own counters); sensor-to-command latency = arrival of the
   command minus arrival of the INS sample it answers (same stamp), both in the
   monitor's clock; CPU per node from /proc (utime + stime over the window, % of one
   core; the composed graph is one process); commands that missed their tick (targets:
   4 processes <= 1 %, composed <= 0.1 % with p99 <= 2 ms).
2. Lockstep, four processes then composed: ticks per second of the graph (mode
   ``proposed`` when registered) next to a bare-message loop of the four-process shape
   (the same message types, counts and QoS per tick, the three tick markers included, no
   numerics) measured in the same run; targets: composed >= 3x real time and >= 5x the
   4-process rate; and the composed graph once more with every message through DDS
   (plant parameter ``intra_process:=false``), the in-process bus's share.  The offline
   loop and the two graphs run ``--repeat`` times, interleaved, and print the median
   with the range (a lockstep rate here varies by +-15 % from run to run); the ratios
   are of the medians.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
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


def real_time(duration: float, compose: bool = False, rt_priority: int = 0) -> dict:
    import rclpy

    from flv_ros import wire as m
    from flv_ros.ros.capture import Capture, spin_in_thread
    from flv_ros.ros.rt_sched import monitor_threads_fifo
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

    # a monitor slower to wake than the loop would shorten the latencies it measures
    with monitor_threads_fifo(rt_priority, source="--rt-priority"):
        res = launch(timing="real-time", duration=duration + 2.0, echo=False, on_up=on_up,
                     capture=False, compose=compose, rt_priority=rt_priority)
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


def lockstep_graph(duration: float, mode: str, compose: bool = False,
                   params: str | None = None) -> tuple[float, dict[str, float]]:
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
                 on_up=on_up, compose=compose, params=params)
    if res["status"] != 0:
        raise RuntimeError(res.get("error"))
    time.sleep(0.1)
    n = duration * RATE
    per_tick = {k: 1e6 * (cpu["end"][k] - v) / n for k, v in cpu.get("start", {}).items()}
    return duration * RATE / res["run_wall_s"], per_tick


def without_intra_process(folder: Path) -> str:
    """A params file: the default one with the composed graph's in-process bus off."""
    import yaml

    from flv_ros.ros.bringup import default_params_file

    src = default_params_file()
    doc = yaml.safe_load(src.read_text()) if src is not None else {}
    doc.setdefault("/**", {}).setdefault("ros__parameters", {})["intra_process"] = False
    path = folder / "no_intra_process.yaml"
    path.write_text(yaml.safe_dump(doc))
    return str(path)


def offline_rate(duration: float, mode: str) -> float:
    """Ticks/s of :func:`flv_ros.core.closed_loop.simulate` (estimator on), this process."""
    from flv_ros.core.closed_loop import simulate
    from flv_ros.core.scenario import load_scenario
    from flv_ros.core.vehicle import load_vehicle

    v = load_vehicle()
    scen = load_scenario(vehicle=v)
    t0 = time.perf_counter()
    simulate(v, scen, mode=mode, duration=duration, with_estimator=True)
    return duration * RATE / (time.perf_counter() - t0)


def _spread(values: list[float]) -> str:
    """``median [min-max]`` of rates (just the value for one run); of an even count the
    lower middle, the run whose figures are printed."""
    med = sorted(values)[(len(values) - 1) // 2]
    if len(values) == 1:
        return f"{med:.0f}"
    return f"{med:.0f} [{min(values):.0f}-{max(values):.0f}]"


def _print_real_time(rt: dict, duration: float, compose: bool, shape: str) -> None:
    ticks = int(rt["ticks"] or 0)
    late = int(rt["late_commands"] or 0)
    target = "<= 0.1 %" if compose else "<= 1 %"
    print(f"real time {RATE:g} Hz, {duration:g} s, {shape}: drops {rt['drops']} "
          f"({rt['samples']} samples seen), plant ticks {ticks}, commands late for their "
          f"tick {late} ({100.0 * late / max(ticks, 1):.2f} %, target {target}), timer "
          f"overruns {rt['overruns']}")
    print(f"  sensor-to-command latency: median {rt['latency_ms_median']:.3f} ms, "
          f"p99 {rt['latency_ms_p99']:.3f} ms" + (" (target p99 <= 2 ms)" if compose else ""))
    print("  CPU per process (% of one core): " + ", ".join(
        f"{n} {c:.1f}" for n, c in rt["cpu_percent"].items()))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="scripts/bench graph", description=__doc__)
    parser.add_argument("--duration", type=float, default=60.0, help="real-time window, s")
    parser.add_argument("--lockstep-duration", type=float, default=10.0,
                        help="simulated seconds of the lockstep runs")
    parser.add_argument("--repeat", type=int, default=3,
                        help="runs of each lockstep measurement (median and range)")
    parser.add_argument("--rt-priority", type=int, default=20, metavar="P",
                        help="real time once more with the nodes under SCHED_FIFO at P "
                             "(rt_priority; 0: not)")
    parser.add_argument("--soak", type=float, default=None, metavar="S",
                        help="soak test instead: real time for S s with the recorder")
    parser.add_argument("--bag", default=None, help="soak: bag folder (default: a temp dir)")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat: expected at least 1")
    if args.soak:
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        from flv_ros.bench.soak import soak

        return soak(args.soak, args.bag)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from flv_ros.ros.bringup import clean_shm, shm_files

    before = shm_files()
    try:
        return _measure(args)
    finally:  # the monitors' FastDDS port files, which rclpy's shutdown leaves behind
        clean_shm(before)


def _measure(args: argparse.Namespace) -> int:
    from flv_ros.core.controller import VIBRATION_MODES
    from flv_ros.ros.rt_sched import rt_priority_refused

    mode = "proposed" if "proposed" in VIBRATION_MODES else "none"
    status = 0
    refused = rt_priority_refused(args.rt_priority) if args.rt_priority else None
    for compose, shape in ((False, "4 node processes"), (True, "composed, 1 process")):
        for prio in dict.fromkeys((0, args.rt_priority)):  # --rt-priority 0: once
            if prio and refused:
                print(f"real time, {shape}, SCHED_FIFO: not measured ({refused})")
                continue
            rt = real_time(args.duration, compose, prio)
            status = status or rt["status"]
            _print_real_time(rt, args.duration, compose,
                             shape + (f", SCHED_FIFO {prio} (rt_priority)" if prio else ""))
    n = int(args.lockstep_duration * RATE)
    from flv_ros.bench.bare_loop import bare_loop

    bare = bare_loop(n)
    # the modes: the best one, and "none" (no estimator numerics: the transport's share)
    for m_ in dict.fromkeys((mode, "none")):
        offline: list[float] = []
        runs: dict[bool, list[tuple[float, dict[str, float]]]] = {False: [], True: []}
        for _ in range(args.repeat):  # interleaved: a slow spell of the host hits all
            offline.append(offline_rate(args.lockstep_duration, m_))
            for compose in (False, True):
                runs[compose].append(lockstep_graph(args.lockstep_duration, m_, compose))
        print(f"offline loop ({m_}, the same numerics without ROS): {_spread(offline)} "
              "ticks/s, the ceiling of any lockstep graph")
        rates = {}
        for compose, shape in ((False, "4 node processes"), (True, "composed, 1 process")):
            got = sorted(runs[compose], key=lambda r: r[0])
            rates[compose], cpu_tick = got[(len(got) - 1) // 2]  # the median run
            print(f"lockstep, {shape} ({m_}): {_spread([r for r, _ in got])} ticks/s = "
                  f"{rates[compose] / RATE:.2f}x real time; {rates[compose] / bare:.2f}x the "
                  f"bare 4-process loop ({bare:.0f} ticks/s)")
            print("  lockstep CPU per tick (us, incl. shutdown; the median run): " + ", ".join(
                f"{k} {c:.0f}" for k, c in cpu_tick.items())
                + f"; total {sum(cpu_tick.values()):.0f}")
        with tempfile.TemporaryDirectory() as tmp:
            dds, _cpu = lockstep_graph(args.lockstep_duration, m_, True,
                                       without_intra_process(Path(tmp)))
        print(f"lockstep, composed, every message through DDS (intra_process:=false, {m_}): "
              f"{dds:.0f} ticks/s; the in-process bus gives {rates[True] / dds:.2f}x")
        print(f"lockstep ({m_}): composed / 4-process {rates[True] / rates[False]:.2f}x "
              f"(target >= 5); composed {rates[True] / RATE:.2f}x real time (target >= 3)")
    return 0 if status == 0 else 1


if __name__ == "__main__":
    sys.exit(main())

