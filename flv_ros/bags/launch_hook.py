"""Hooks for the bring-up: the recorder's command line and parameters.

``flv-ros launch --bag DIR`` and ``scripts/run`` start the recorder with
:func:`recorder_command` next to the graph and add ``recorder`` to the plant's
``wait_for`` (so tick 0 waits until every topic is subscribed); the recorder is stopped
(SIGINT) after the graph's producers, so it takes every message still in flight.
:func:`flv_ros.ros.record_run.record_graph_run` does all of that for one run.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path


def recorder_params(
    *, bag_dir: str | Path, timing: str = "lockstep", vibration_control: str = "",
    duration_s: float | None = None, vehicle: str | None = None, scenario: str | None = None,
    rate_hz: float | None = None, params_file: str | Path | None = None,
    storage: str = "mcap", extra: Mapping[str, object] | None = None,
) -> dict[str, object]:
    """The recorder's parameters for one run (what the bag then stores about it)."""
    p: dict[str, object] = {
        "bag_path": str(Path(bag_dir).absolute()),
        "storage": storage,
        "timing": timing,
        "vibration_control": vibration_control,
        "duration_s": float(duration_s or 0.0),
        "vehicle_file": str(Path(vehicle).resolve()) if vehicle else "",
        "scenario_file": str(Path(scenario).resolve()) if scenario else "",
        "params_files": str(Path(params_file).resolve()) if params_file else "",
    }
    if rate_hz:
        p["rate_hz"] = float(rate_hz)
    p.update(extra or {})
    return p


def recorder_command(bag_dir: str | Path, params: Mapping[str, object] | None = None
                     ) -> list[str]:
    """Command line starting the recorder on ``bag_dir`` with ``params`` (``-p`` each).

    ``params`` are recorder parameters (see :func:`recorder_params`); ``bag_path`` is
    set from ``bag_dir``.  Call :func:`flv_ros.bags.preflight.check_output_path` first
    to refuse a bad path before anything starts.
    """
    p = dict(params or {})
    p["bag_path"] = str(Path(bag_dir).absolute())
    cmd = [sys.executable, "-m", "flv_ros.ros.recorder_node", "--ros-args"]
    for k, v in p.items():
        if isinstance(v, bool):
            v = "true" if v else "false"
        elif isinstance(v, str) and v == "":
            v = "''"
        cmd += ["-p", f"{k}:={v}"]
    return cmd
