"""Design synthesis and analysis speed: cold synthesis of ``classical`` and ``robust``,
and ``flv-ros analyze`` for every design at the nine points with the designs cached.

Baseline of the same run: the analysis of the rigid autopilot alone (``none``, nine
points); every figure is also printed as a ratio to it.  The cold syntheses run with an
empty temporary cache (``FLV_ROS_CACHE``); the analysis of all designs runs after them
(warm cache), the L1 check of ``proposed`` included: target <= 60 s per vehicle.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
import warnings
from pathlib import Path

from flv_ros.core.analysis import analyze
from flv_ros.core.designs.classical import classical_design
from flv_ros.core.designs.robust import robust_table
from flv_ros.core.linear_loop import LINEAR_MODES
from flv_ros.core.vehicle import load_vehicle


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench synthesis")
    ap.add_argument("--vehicle", action="append",
                    help="vehicle YAML (repeatable; default: the default and the benchmark)")
    args = ap.parse_args(argv)
    data = Path(__file__).resolve().parents[1] / "data"
    paths = args.vehicle or [None, str(data / "vehicle_benchmark.yaml")]
    old = os.environ.get("FLV_ROS_CACHE")
    warnings.simplefilter("ignore")
    try:
        for path in paths:
            vehicle = load_vehicle(path)
            with tempfile.TemporaryDirectory() as tmp:
                os.environ["FLV_ROS_CACHE"] = tmp
                base = _timed(lambda v=vehicle: analyze(v, modes=("none",), with_l1=False))
                t_cls = _timed(lambda v=vehicle: classical_design(v))
                t_rob = _timed(lambda v=vehicle: [robust_table(v, p) for p in ("pitch", "yaw")])
                t_all = _timed(lambda v=vehicle: analyze(v, modes=LINEAR_MODES))
            print(f"vehicle {vehicle.name}: baseline analyze(none, 9 points) {base:.2f} s; "
                  f"cold classical synthesis {t_cls:.1f} s ({t_cls / base:.0f}x); cold robust "
                  f"synthesis, 2 planes x 9 points {t_rob:.1f} s ({t_rob / base:.0f}x); "
                  f"analyze all {len(LINEAR_MODES)} designs, 9 points, cached {t_all:.1f} s "
                  f"({t_all / base:.0f}x; target <= 60 s)", flush=True)
    finally:
        if old is None:
            os.environ.pop("FLV_ROS_CACHE", None)
        else:
            os.environ["FLV_ROS_CACHE"] = old
    return 0
