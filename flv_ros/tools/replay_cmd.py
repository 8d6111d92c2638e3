"""``flv-ros replay BAG``: republish a bag on the graph, or re-run the bag's run.

* ``flv-ros replay BAG [--topics T ...] [--speed X]``: the recorded topics with their
  original timing (raw messages, recorded QoS);
* ``--lockstep``: tick by tick, each tick only after the previous one was answered on
  ``--pace-topic`` (default ``/flv/controller/command``), e.g. the recorded INS stream
  ``--topics /clock /flv/ins/rate /flv/ins/angle`` into fresh estimator and controller
  nodes (``--wait-for estimator,controller`` waits for them to report ready);
* ``--rerun``: re-run the run the bag describes (its vehicle, scenario, mode) offline,
  or with ``--graph`` through the node graph in lockstep, and compare every recorded
  series and summary metric; exit 0 if identical (within ``--rtol``), 1 naming what
  moved and by how much.

Bags of an older layout version are accepted: they are republished in today's layout,
with the tick markers (:func:`flv_ros.bags.upgrade.upgrade`), and ``--rerun`` scores the
bag in the layout it was recorded with (:mod:`flv_ros.bags.verified`).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from flv_ros.core.errors import InputError
from flv_ros.tools.launch_cmd import START_TIMEOUT_S


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", metavar="BAG", help="bag folder")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC", help="topics to republish "
                        "(default: all but /diagnostics and the run info)")
    parser.add_argument("--lockstep", action="store_true", help="tick by tick, paced by "
                        "--pace-topic")
    parser.add_argument("--pace-topic", default="/flv/controller/command",
                        help="lockstep: the topic answering each tick")
    parser.add_argument("--speed", type=float, default=1.0, help="original timing: rate "
                        "factor (2 = twice as fast)")
    parser.add_argument("--wait-for", default="", metavar="NODES",
                        help="comma-separated nodes that must report ready first")
    parser.add_argument("--start-timeout", type=float, default=START_TIMEOUT_S, metavar="S")
    parser.add_argument("--rerun", action="store_true", help="re-run the bag's run and "
                        "compare")
    parser.add_argument("--graph", action="store_true", help="--rerun through the node "
                        "graph (lockstep) instead of the offline loop")
    parser.add_argument("--rtol", type=float, default=0.0, help="--rerun: relative "
                        "tolerance (default 0: identical)")


def rerun(bag: str, *, graph: bool, rtol: float = 0.0) -> tuple[list, list]:
    """Re-run a bag's run; returns (series differences, metric differences)."""
    from flv_ros.bags import compare
    from flv_ros.bags.result import load_run
    from flv_ros.core.closed_loop import simulate
    from flv_ros.tools.summary import only_in_offline, summarize

    old = load_run(bag, with_estimator=True)
    mode = old.result.mode
    if graph:
        from flv_ros.ros.record_run import new_domain_id, record_graph_run, ros_env

        tmp = Path(tempfile.mkdtemp(prefix="flv_ros_rerun_"))
        info = old.info
        vfile, sfile = tmp / "vehicle.yaml", tmp / "scenario.yaml"
        vfile.write_text(info["vehicle_yaml"], encoding="utf-8")
        sfile.write_text(info["scenario_yaml"], encoding="utf-8")
        record_graph_run(tmp / "bag", duration_s=float(info.get("duration_s") or 0) or None,
                         vibration_control=mode, vehicle=str(vfile), scenario=str(sfile),
                         env=ros_env(new_domain_id(), shm=True))
        new = load_run(str(tmp / "bag"), with_estimator=True).result
    else:
        new = simulate(old.vehicle, old.scenario, mode=mode, with_estimator=True)
    series = compare.compare_series(old.result, new, rtol=rtol)
    s_old = summarize(load_run(bag).result, old.scenario)
    if not graph:
        new = simulate(old.vehicle, old.scenario, mode=mode)
    s_new = summarize(new, old.scenario)
    metrics = [d for d in compare.compare_metrics(s_old, s_new, rtol=rtol)
               if not only_in_offline(d.what)]
    return series, metrics


def run(args: argparse.Namespace) -> int:
    if not Path(args.bag).exists():
        raise InputError("no such bag", source=args.bag)
    if not args.speed > 0:
        raise InputError(f"must be > 0, got {args.speed}", source="--speed")
    if args.rerun:
        from flv_ros.bags import compare

        series, metrics = rerun(args.bag, graph=args.graph, rtol=args.rtol)
        how = "graph (lockstep)" if args.graph else "offline loop"
        if not series and not metrics:
            print(f"rerun ({how}): identical to {args.bag}: every series and metric")
            return 0
        print(f"rerun ({how}) differs from {args.bag}:\n{compare.report(series + metrics)}")
        return 1
    import rclpy

    from flv_ros.ros.replay_node import Replayer, load_recorded, replay
    from flv_ros.ros.runner import make_executor

    rec = load_recorded(args.bag, args.topics)
    rclpy.init(args=["flv-ros-replay"])
    node = Replayer(rec, pace_topic=args.pace_topic if args.lockstep else None,
                    wait_for=[w.strip() for w in args.wait_for.split(",") if w.strip()])
    executor = make_executor("events")
    executor.add_node(node)
    try:
        out = replay(node, executor, lockstep=args.lockstep, speed=args.speed,
                     start_timeout_s=args.start_timeout)
    except RuntimeError as exc:
        print(f"flv-ros replay: error: {exc}", file=sys.stderr)
        return 1
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown(timeout_sec=1.0)
        rclpy.try_shutdown()
    print(f"replayed {out['messages']} messages of {len(rec.names)} topics in "
          f"{out['wall_s']:.2f} s ({'lockstep' if args.lockstep else 'original timing'})",
          file=sys.stderr)
    return 0
