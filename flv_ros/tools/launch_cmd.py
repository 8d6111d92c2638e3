"""``flv-ros launch``: bring the whole node graph up, run it, bring it down.

Every node is its own process.  The command waits for the graph to be up (the plant
starts ticking only once every node reports ready), runs for ``--duration`` simulated
seconds (the plant stops and exits; in real time that is the same span of wall time)
or until SIGINT/SIGTERM, stops the nodes producers first, leaves no process and no
FastDDS shared-memory file behind, and exits non-zero naming any node that failed.

With ``--compose`` the four nodes run in one process (``graph``,
:mod:`flv_ros.ros.graph_node`): the same nodes and topics, without a process hop per
message.

With ``--out DIR`` the node logs go to ``DIR/logs/`` and the captured run is scored like
``flv-ros sim`` into ``DIR/summary.json`` (:mod:`flv_ros.tools.launch_score`); in real
time the summary also holds the late share, the overruns and the sensor-to-command
latency percentiles.  A capture missing any tick the plant ran (its own record) is not
scored: the command exits 1 naming the ticks captured against the ticks run.  With ``--bag DIR`` the
recorder (:mod:`flv_ros.bags.launch_hook`) records every topic of the contract into a
bag at DIR; the plant waits for it before tick 0.  Composed, the recorder is a node of
the ``graph`` process (``graph --record``), so no loop message is written to DDS for it,
and it finishes the bag before the process exits; with four processes it is its own
process, stopped after the graph.

With ``--rt-priority P`` (real time) every node process runs its threads under
SCHED_FIFO at priority P (the nodes' ``rt_priority`` parameter), and so does the
capture's thread; the command refuses before anything starts when the kernel would
refuse (no CAP_SYS_NICE, no rtprio limit).

Faults: the scenario's ``faults:`` act inside the nodes (INS, plant) exactly as offline;
a ``node_restart`` fault is carried out here: the named node is killed (SIGKILL) at the
fault's time and started again (lockstep: the plant holds the tick until the new
instance reports ready; real time: at that wall time after the graph came up).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

from flv_ros.core.errors import InputError
from flv_ros.tools.launch_score import IncompleteRun, write_summary

__all__ = ["IncompleteRun", "add_arguments", "launch", "run", "write_summary"]

TIMINGS = ("real-time", "lockstep")
START_TIMEOUT_S = 60.0  # longest wait for the graph to come up (--start-timeout), s


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--params", metavar="FILE",
                        help="ROS 2 parameter file for the nodes (default config/flv_ros.yaml)")
    parser.add_argument("--mode", choices=TIMINGS, default="lockstep", help="timing mode")
    parser.add_argument("--duration", type=float, default=None, metavar="S",
                        help="simulated run length, s (default: the scenario's)")
    parser.add_argument("--vibration-control", default="none", metavar="MODE",
                        help="controller's vibration-control mode (none, proposed, ...)")
    parser.add_argument("--out", metavar="DIR", help="run folder: logs, summary.json")
    parser.add_argument("--vehicle", help="vehicle YAML (default: packaged)")
    parser.add_argument("--scenario", help="scenario YAML (default: packaged)")
    parser.add_argument("--rate", type=float, default=None, metavar="HZ", help="graph rate, Hz")
    parser.add_argument("--start-timeout", type=float, default=START_TIMEOUT_S, metavar="S",
                        help="longest wait for the graph to come up, s")
    parser.add_argument("--quiet", action="store_true", help="do not echo node output")
    parser.add_argument("--bag", metavar="DIR", help="record the run into a bag at DIR")
    parser.add_argument("--compose", action="store_true",
                        help="run the four nodes in one process (the composed graph)")
    parser.add_argument("--rt-priority", type=int, default=0, metavar="P",
                        help="real time: run the node processes under SCHED_FIFO at priority "
                             "P (1-98; needs CAP_SYS_NICE or an rtprio limit)")
    parser.add_argument("--node-wrapper", action="append", default=[], metavar="NODE=CMD",
                        help="start NODE under the command CMD (split on spaces), e.g. "
                             "'estimator=ip netns exec ns_b'; repeatable")


def _check(args: argparse.Namespace) -> None:
    from flv_ros.core.controller import VIBRATION_MODES

    if args.vibration_control not in VIBRATION_MODES:
        raise InputError(f"unknown mode {args.vibration_control!r}; available: "
                         f"{', '.join(VIBRATION_MODES)}", source="--vibration-control")
    if args.duration is not None and not args.duration > 0:
        raise InputError(f"must be > 0, got {args.duration}", source="--duration")
    if args.params is not None and not Path(args.params).is_file():
        raise InputError("file not found", source=args.params)
    for flag, path in (("--vehicle", args.vehicle), ("--scenario", args.scenario)):
        if path is not None and not Path(path).is_file():
            raise InputError("file not found", source=f"{flag} {path}")
    if args.rate is not None and not 10.0 <= args.rate <= 5000.0:
        raise InputError(f"must be in [10, 5000], got {args.rate:g}", source="--rate")
    prio = getattr(args, "rt_priority", 0)  # scripts/run has no --rt-priority
    if prio:
        from flv_ros.ros.rt_sched import rt_priority_refused

        if not 1 <= prio <= 98:
            raise InputError(f"must be in [1, 98], got {prio}", source="--rt-priority")
        if args.mode != "real-time":
            raise InputError("real time only (a lockstep run has no deadline)",
                             source="--rt-priority")
        why = rt_priority_refused(prio)
        if why:
            raise InputError(why, source="--rt-priority")


def launch(
    *, timing: str = "lockstep", duration: float | None = None, vibration_control: str = "none",
    params: str | None = None, out: str | Path | None = None, vehicle: str | None = None,
    scenario: str | None = None, rate: float | None = None,
    start_timeout: float = START_TIMEOUT_S,
    echo: bool = True, capture: bool = False, stop_event: threading.Event | None = None,
    on_up: Any = None, env: dict[str, str] | None = None, bag: str | Path | None = None,
    wrappers: dict[str, list[str]] | None = None, compose: bool = False, rt_priority: int = 0,
) -> dict[str, Any]:
    """Run the graph once; returns ``{"status", "failed", "wall_s", "ticks_per_s", ...}``.

    With ``capture`` the launching process subscribes to the sample topics (the plant
    waits for it) and the result holds the :class:`~flv_ros.ros.capture.Capture` node.
    ``on_up(graph, capture)`` is called once the graph is up; ``env`` is added to the
    nodes' environment.
    """
    import rclpy

    from flv_ros.ros.bringup import Graph, GraphError

    common: dict[str, Any] = {}
    if vehicle:
        common["vehicle_file"] = str(Path(vehicle).resolve())
    if scenario:
        common["scenario_file"] = str(Path(scenario).resolve())
    if rate:
        common["rate_hz"] = float(rate)
    if rt_priority:
        common["rt_priority"] = int(rt_priority)
    out_dir = Path(out) if out else None
    log_dir = out_dir / "logs" if out_dir else None
    overrides = {"*": common, "plant": {"start_timeout_s": float(start_timeout)}}
    restarts = node_restarts(scenario, vehicle)
    if compose and (restarts or wrappers):
        raise InputError("node_restart faults and node wrappers need the 4-process graph "
                         "(the composed graph is one process)", source="--compose")
    bag_path = None
    if bag:
        from flv_ros.bags.preflight import check_output_path

        bag_path = check_output_path(bag, source="--bag")  # refused before anything starts
    cap = th = stop_spin = None
    monitor_rt = contextlib.ExitStack()  # the capture's threads under rt_priority, for the run
    node_args: dict[str, list[str]] = {}
    if capture:
        rclpy.init(args=["flv-ros-launch"])
    if capture and compose:  # the capture runs inside the composed process
        import tempfile

        cap_dir = Path(tempfile.mkdtemp(prefix="flv_ros_capture_"))
        node_args["graph"] = ["--capture", str(cap_dir / "capture.pickle")]
    elif capture:
        from flv_ros.ros.capture import Capture, spin_in_thread

        cap_rate = rate or _scenario_rate(scenario, vehicle)
        depth = 1000
        if timing == "lockstep" and params is None:  # queues as deep as the run: a capture
            depth = min(100000, _run_ticks(scenario, vehicle, duration, cap_rate) + 1000)
            common["qos_depth"] = depth  # in another process that falls behind loses nothing
        cap = Capture(rate_hz=cap_rate, qos_depth=depth)
        th, stop_spin, _ex = spin_in_thread(cap)
        if timing == "real-time":  # its arrival times are the latency figures
            from flv_ros.ros.rt_sched import monitor_threads_fifo

            monitor_rt.enter_context(monitor_threads_fifo(rt_priority, source="--rt-priority"))
    extra = (["capture"] if capture else []) + (["recorder"] if bag_path else [])
    run_kw = {"timing": timing, "duration": duration, "vibration_control": vibration_control,
              "vehicle": vehicle, "scenario": scenario, "rate": rate}
    in_process = None  # composed: the recorder is a node of the graph process
    if bag_path is not None and compose:
        from flv_ros.ros.bringup import default_params_file

        in_process = _recorder_params(bag_path, params or default_params_file(), run_kw)
    graph = Graph(timing=timing, duration_s=duration or 0.0,
                  vibration_control=vibration_control, params_file=params,
                  overrides=overrides, log_dir=log_dir, echo=echo,
                  wait_for_extra=extra, env=env, restarts=restarts, wrappers=wrappers,
                  compose=compose, node_args=node_args, recorder=in_process)
    stop = stop_event or threading.Event()
    result: dict[str, Any] = {"status": 0, "failed": [], "interrupted": False}
    t0 = time.perf_counter()
    rec = None
    try:
        if bag_path is not None and in_process is None:
            rec = _start_recorder(graph, _recorder_params(bag_path, graph.params_file, run_kw))
        graph.start()
        try:
            graph.wait_up(start_timeout + 30.0)
            if on_up is not None:
                on_up(graph, cap)
            finished = graph.wait_done(None, stop=stop)
            result["interrupted"] = not finished
        except GraphError as exc:
            result["status"] = 1
            result["error"] = str(exc)
            result["failed"] = graph.failed() or ["plant"]
    finally:
        codes = graph.stop()
        if rec is not None:
            result["recorder_rc"] = _stop_recorder(rec)
            if result["recorder_rc"] != 0 and result["status"] == 0:
                result["status"] = 1
                result["failed"] = ["recorder"]
                result["error"] = f"recorder exited with {result['recorder_rc']}"
        if cap is not None:
            time.sleep(0.1)
            stop_spin.set()
            th.join(2.0)
            monitor_rt.close()
        elif node_args.get("graph"):
            cap = _load_capture(Path(node_args["graph"][1]))
    result["wall_s"] = time.perf_counter() - t0
    result["exit_codes"] = codes
    bad = [n for n, c in codes.items() if c not in (0, 130, 143, -2, -15)]
    if bad and result["status"] == 0:
        result["status"] = 1
        result["failed"] = bad
        result["error"] = "exited with " + ", ".join(f"{n} {codes[n]}" for n in bad)
        said = [x.strip() for x in graph.procs[graph.main].lines if "[recorder] error" in x]
        if in_process is not None and said:  # the in-process recorder's one line
            result.update(failed=["recorder"], error=said[-1])
    if graph.t_up is not None and graph.t_done is not None:
        result["run_wall_s"] = graph.t_done - graph.t_up
    result["removed_shm"] = graph.removed_shm
    result["graph"] = graph
    result["capture"] = cap
    return result


def _load_capture(path: Path) -> Any:
    """The composed process's capture record (None when it left none), file removed."""
    import shutil

    from flv_ros.ros.graph_node import load_capture

    try:
        return load_capture(path) if path.is_file() else None
    finally:
        shutil.rmtree(path.parent, ignore_errors=True)


def _wrappers(items: list[str]) -> dict[str, list[str]]:
    out = {}
    for item in items:
        node, sep, cmd = item.partition("=")
        if not sep or node not in ("plant", "ins", "estimator", "controller") or not cmd.split():
            raise InputError(f"expected NODE=CMD with NODE one of plant, ins, estimator, "
                             f"controller, got {item!r}", source="--node-wrapper")
        out[node] = cmd.split()
    return out


def node_restarts(scenario: str | None, vehicle: str | None) -> list[tuple[float, str]]:
    """(time s, node) of the scenario's ``node_restart`` faults (the plant is refused)."""
    from flv_ros.core.scenario import load_scenario
    from flv_ros.core.vehicle import load_vehicle

    sc = load_scenario(scenario, vehicle=load_vehicle(vehicle))
    out = []
    for i, f in enumerate(sc.faults):
        if f.kind != "node_restart":
            continue
        if f.node not in ("ins", "estimator", "controller"):
            raise InputError(f"node_restart of {f.node!r} is not supported by flv-ros launch "
                             "(restarting the plant restarts the run; the recorder is "
                             "restarted by its own tooling)", source=f"faults[{i}].node")
        out.append((f.start_s, f.node))
    return out


def _recorder_params(bag: Path, params_file: str | Path | None, run_kw: dict[str, Any]
                     ) -> dict[str, object]:
    from flv_ros.bags.launch_hook import recorder_params

    return recorder_params(
        bag_dir=bag, timing=run_kw["timing"], vibration_control=run_kw["vibration_control"],
        duration_s=run_kw["duration"], vehicle=run_kw["vehicle"], scenario=run_kw["scenario"],
        rate_hz=run_kw["rate"], params_file=params_file)


def _start_recorder(graph: Any, params: dict[str, object]) -> Any:
    """The recorder as its own process (the 4-process graph)."""
    import subprocess

    from flv_ros.bags.launch_hook import recorder_command

    bag = Path(str(params["bag_path"]))
    log = graph.log_dir / "recorder.log" if graph.log_dir else None
    if log is not None:
        log.parent.mkdir(parents=True, exist_ok=True)
    out = open(log, "w") if log else subprocess.DEVNULL  # noqa: SIM115 - closed in _stop
    proc = subprocess.Popen(recorder_command(bag, params), env=graph.env, stdout=out,
                            stderr=subprocess.STDOUT, start_new_session=True)
    proc.log_file = out  # type: ignore[attr-defined]
    return proc


def _stop_recorder(proc: Any) -> int:
    import signal
    import subprocess

    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        rc = proc.wait(60)
    except subprocess.TimeoutExpired:
        proc.kill()
        rc = proc.wait(5)
    if hasattr(proc.log_file, "close"):
        proc.log_file.close()
    return rc


def _run_ticks(scenario: str | None, vehicle: str | None, duration: float | None,
               rate: float) -> int:
    from flv_ros.core.scenario import load_scenario
    from flv_ros.core.vehicle import load_vehicle

    sc = load_scenario(scenario, vehicle=load_vehicle(vehicle))
    return int(round((duration or sc.duration_s) * rate))


def _scenario_rate(scenario: str | None, vehicle: str | None) -> float:
    from flv_ros.core.scenario import load_scenario
    from flv_ros.core.vehicle import load_vehicle

    return load_scenario(scenario, vehicle=load_vehicle(vehicle)).rate_hz


def run(args: argparse.Namespace) -> int:
    _check(args)
    stop = threading.Event()

    def on_signal(signum: int, _frame: Any) -> None:
        stop.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    capture = bool(args.out)
    result: dict[str, Any] = {}
    try:
        result = launch(
            timing=args.mode, duration=args.duration, vibration_control=args.vibration_control,
            params=args.params, out=args.out, vehicle=args.vehicle, scenario=args.scenario,
            rate=args.rate, start_timeout=args.start_timeout, echo=not args.quiet,
            capture=capture, stop_event=stop, bag=getattr(args, "bag", None),
            wrappers=_wrappers(getattr(args, "node_wrapper", [])),
            compose=bool(getattr(args, "compose", False)),
            rt_priority=int(getattr(args, "rt_priority", 0)),
        )
        if capture and result["status"] == 0 and not result["interrupted"]:
            try:
                s = write_summary(result, out=Path(args.out), timing=args.mode,
                                  vibration_control=args.vibration_control,
                                  vehicle=args.vehicle, scenario=args.scenario,
                                  duration=args.duration)
            except IncompleteRun as exc:
                result.update(status=1, error=str(exc), failed=["capture"])
            else:
                keys = ("mode", "stable", "bending_rms_q_T")
                brief = {k: s[k] for k in keys}
                if args.mode != "lockstep":
                    brief.update({k: s["graph"][k] for k in ("late_share", "latency_ms_p99")})
                print(json.dumps(brief))
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if capture:
            import rclpy

            from flv_ros.ros.bringup import clean_shm

            if result.get("capture") is not None:
                result["capture"].destroy_node()
            rclpy.try_shutdown()
            if result.get("graph") is not None:  # the capture participant's files
                clean_shm(result["graph"].shm_before)
    if result["status"] != 0:
        print(f"flv-ros launch: error: {result.get('error') or 'node failed'} "
              f"(failed: {', '.join(result['failed'])})", file=sys.stderr)
        return 1
    wall = result.get("run_wall_s")
    print(f"flv-ros launch: {args.mode} run "
          f"{'interrupted' if result['interrupted'] else 'complete'}"
          + (f" in {wall:.2f} s of wall time" if wall else ""), file=sys.stderr)
    return 130 if result["interrupted"] else 0
