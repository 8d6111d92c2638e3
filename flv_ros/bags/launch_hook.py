"""Hooks for the bring-up: the recorder's command line, and one recorded graph run.

``flv-ros launch --bag DIR`` and ``scripts/run`` start the recorder with
:func:`recorder_command` next to the graph and add ``recorder`` to the plant's
``wait_for`` (so tick 0 waits until every topic is subscribed); the recorder is stopped
(SIGINT) after the graph's producers, so it takes every message still in flight.
:func:`record_graph_run` does all of that with :class:`flv_ros.ros.bringup.Graph`.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from flv_ros.bags.preflight import check_output_path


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


def record_graph_run(
    bag_dir: str | Path, *, timing: str = "lockstep", duration_s: float | None = None,
    vibration_control: str = "none", vehicle: str | None = None, scenario: str | None = None,
    env: Mapping[str, str] | None = None, log_dir: str | Path | None = None,
    start_timeout: float = 60.0, recorder_extra: Mapping[str, object] | None = None,
) -> dict[str, Any]:
    """Run the graph once with the recorder; returns exit codes and timings.

    Raises
    ------
    flv_ros.core.errors.InputError
        If the bag path is refused (before anything starts).
    RuntimeError
        If the graph or the recorder fails.
    """
    from flv_ros.ros.bringup import Graph

    bag = check_output_path(bag_dir, source="bag")
    log_dir = Path(log_dir) if log_dir else bag.parent / f".{bag.name}.logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    overrides: dict[str, dict[str, object]] = {"*": {}}
    if vehicle:
        overrides["*"]["vehicle_file"] = str(Path(vehicle).resolve())
    if scenario:
        overrides["*"]["scenario_file"] = str(Path(scenario).resolve())
    graph = Graph(timing=timing, duration_s=duration_s or 0.0,
                  vibration_control=vibration_control, overrides=overrides, log_dir=log_dir,
                  env=env, wait_for_extra=["recorder"])
    params = recorder_params(bag_dir=bag, timing=timing, vibration_control=vibration_control,
                             duration_s=duration_s, vehicle=vehicle, scenario=scenario,
                             params_file=graph.params_file, extra=recorder_extra)
    rec_log = open(log_dir / "recorder.log", "w")  # noqa: SIM115 - closed below
    rec = subprocess.Popen(recorder_command(bag, params), env=graph.env, stdout=rec_log,
                           stderr=subprocess.STDOUT, start_new_session=True)
    t0 = time.perf_counter()
    out: dict[str, Any] = {"bag": str(bag), "log_dir": str(log_dir)}
    try:
        graph.start()
        graph.wait_up(start_timeout + 30.0)
        out["finished"] = graph.wait_done(None)
    finally:
        codes = graph.stop()
        if rec.poll() is None:
            rec.send_signal(signal.SIGINT)
        try:
            out["recorder_rc"] = rec.wait(60)
        except subprocess.TimeoutExpired:
            rec.kill()
            out["recorder_rc"] = rec.wait(5)
        rec_log.close()
    out["exit_codes"] = codes
    out["wall_s"] = time.perf_counter() - t0
    if graph.t_up is not None and graph.t_done is not None:
        out["run_wall_s"] = graph.t_done - graph.t_up
    if out["recorder_rc"] != 0:
        raise RuntimeError(f"recorder exited with {out['recorder_rc']}: "
                           f"{(log_dir / 'recorder.log').read_text()[-2000:]}")
    return out
