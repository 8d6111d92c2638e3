"""What ``scripts/run`` runs: the node graph in lockstep on the default vehicle and scenario.

The four nodes (plant, ins, estimator, controller) composed in one process
(``--processes``: four node processes) in lockstep, with the best
vibration-control mode registered (``proposed`` when it exists, else ``none``); the
launching process captures the sample topics and scores them with the same code as
``flv-ros sim`` (:func:`flv_ros.tools.summary.summarize`).  Results go to
``runs/<timestamp>/`` (``summary.json``, ``timeseries.npz``, ``logs/``, and the rosbag2
bag of the run in ``bag/`` recorded by the recorder node, inside the composed process, or
as its own process with ``--processes``) and a short summary is printed.  A capture
missing any tick the plant ran is not scored: exit 1, naming the ticks captured against
the ticks run.  ``--offline`` runs ``flv-ros sim`` instead (no ROS needed).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

PREFERRED = ("proposed", "adaptive-notch", "notch", "none")


def best_mode() -> str:
    from flv_ros.core.controller import VIBRATION_MODES

    return next(m for m in PREFERRED if m in VIBRATION_MODES)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog="scripts/run", description=__doc__.splitlines()[0])
    parser.add_argument("--mode", default=None, help="vibration-control mode (default: best)")
    parser.add_argument("--duration", type=float, default=None, help="simulated seconds")
    parser.add_argument("--out", default=None, help="run folder (default runs/<timestamp>)")
    parser.add_argument("--offline", action="store_true", help="offline closed loop, no ROS")
    parser.add_argument("--processes", action="store_true",
                        help="run the four nodes as four processes (default: composed)")
    parser.add_argument("--no-bag", action="store_true", help="do not record the run to a bag")
    args = parser.parse_args(argv)
    mode = args.mode or best_mode()
    out = Path(args.out or Path("runs") / time.strftime("%Y%m%d-%H%M%S"))
    if args.offline:
        from flv_ros.tools.cli import main as cli_main

        extra = ["--duration", str(args.duration)] if args.duration else []
        return cli_main(["sim", "--mode", mode, "--out", str(out), *extra])
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from flv_ros.tools import launch_cmd

    ns = argparse.Namespace(
        params=None, mode="lockstep", duration=args.duration, vibration_control=mode,
        out=str(out), vehicle=None, scenario=None, rate=None,
        start_timeout=launch_cmd.START_TIMEOUT_S, quiet=True,
        bag=None if args.no_bag else str(out / "bag"), compose=not args.processes)
    t0 = time.perf_counter()
    rc = launch_cmd.run(ns)
    if rc != 0:
        return rc
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    g = summary.get("graph", {})
    q = ", ".join(f"{x:.2e}" for x in summary["bending_rms_q_T"])
    d = ", ".join(f"{x:.2e}" for x in summary["bending_rms_delta"])
    shape = "4 node processes" if args.processes else "4 nodes composed in one process"
    print(f"graph lockstep ({shape}), mode {mode}: {g.get('ticks')} ticks in "
          f"{g.get('wall_s')} s ({time.perf_counter() - t0:.1f} s total); stable="
          f"{summary['stable']}; bending RMS q_T [{q}] rad/s, delta [{d}] rad; "
          f"peak delta {summary['peak_delta_rad']:.4f} rad -> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
