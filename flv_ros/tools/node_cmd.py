"""``flv-ros node NAME [--ros-args ...]``: start one ROS 2 node of the graph.

The pip equivalent of ``ros2 run flv_ros NAME``: everything after NAME is handed to
rclpy untouched (``--ros-args -p rate_hz:=500.0 --params-file config/flv_ros.yaml
-r __node:=plant2`` ...).  Nodes: plant, ins, estimator, controller (and recorder when
it is installed), and graph: the four loop nodes in one process.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
from collections.abc import Sequence

from flv_ros.wire.nodes import NODES, node


def available() -> list[str]:
    """Node names (of the registry) whose module exists in this installation."""
    return [n.name for n in NODES if importlib.util.find_spec(n.module)]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", choices=available(), help="node to start")
    parser.add_argument("ros_args", nargs=argparse.REMAINDER,
                        help="standard ROS arguments: --ros-args -p NAME:=VALUE "
                             "--params-file FILE -r FROM:=TO ...")


def run(args: argparse.Namespace) -> int:
    return main([args.name, *args.ros_args])


def main(argv: Sequence[str] | None = None) -> int:
    """Start node ``argv[0]`` with the remaining arguments; returns its exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    names = available()
    if not argv or argv[0] in ("-h", "--help"):
        print(f"usage: flv-ros node {{{','.join(names)}}} [--ros-args ...]\n\n"
              + (__doc__ or "").strip(), file=sys.stderr if not argv else sys.stdout)
        return 0 if argv else 2
    name = argv[0]
    if name not in names:
        print(f"flv-ros node: error: unknown node {name!r}; available: {', '.join(names)}",
              file=sys.stderr)
        return 2
    module = importlib.import_module(node(name).module)
    return int(module.main([f"flv-ros-{name}", *argv[1:]]) or 0)


if __name__ == "__main__":
    sys.exit(main())
