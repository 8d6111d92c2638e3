"""The ``flv-ros`` command line: one sub-command per module in :mod:`flv_ros.tools`.

Each command module defines ``add_arguments(parser)`` and ``run(args) -> int``.
Input errors (:class:`flv_ros.core.errors.InputError`) print one line and exit 2.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
from collections.abc import Sequence

from flv_ros import __version__
from flv_ros.core.errors import InputError

# name -> (module, one-line help); modules are imported only when their command runs
COMMANDS: dict[str, tuple[str, str]] = {
    "sim": ("flv_ros.tools.sim_cmd", "run the offline closed loop (no ROS)"),
    "estimate": ("flv_ros.tools.estimate_cmd", "estimate bending frequencies from a CSV of rates"),
    "analyze": ("flv_ros.tools.analyze_cmd", "stability margins and the L1 small-gain check"),
    "robustness": ("flv_ros.tools.robustness_cmd",
                   "worst case over the plant's uncertainty box and a mu bound"),
    "bound": ("flv_ros.tools.bound_cmd", "measure the controller's frequency error (L1 bound L)"),
    "report": ("flv_ros.tools.report_cmd", "run all vibration-control modes and write a report"),
    "montecarlo": ("flv_ros.tools.montecarlo_cmd", "Monte Carlo campaign over dispersed vehicles"),
    "node": ("flv_ros.tools.node_cmd", "start one ROS 2 node (plant, ins, estimator, ...)"),
    "launch": ("flv_ros.tools.launch_cmd", "bring the whole node graph up and down"),
    "bag": ("flv_ros.tools.bag_cmd", "inspect, score and export rosbag2 bags"),
    "replay": ("flv_ros.tools.replay_cmd", "republish or re-run a recorded bag"),
}


def _available() -> dict[str, tuple[str, str]]:
    return {
        name: spec
        for name, spec in COMMANDS.items()
        if importlib.util.find_spec(spec[0]) is not None
    }


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="flv-ros",
        description="flv_ros: SIL bench for vibration control of a flexible launch vehicle",
    )
    parser.add_argument("--version", action="version", version=f"flv_ros {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, (module_name, help_text) in _available().items():
        module = importlib.import_module(module_name)
        p = sub.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    # `flv-ros node NAME --ros-args ...` hands everything after NAME to rclpy untouched
    if len(argv) >= 1 and argv[0] == "node" and "node" in _available():
        from flv_ros.tools import node_cmd

        return node_cmd.main(argv[1:])
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except InputError as exc:
        print(f"flv-ros {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
