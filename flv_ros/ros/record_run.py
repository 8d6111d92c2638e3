"""One recorded graph run: the graph (:class:`flv_ros.ros.bringup.Graph`) with the recorder.

The recorder starts first with the command line of :mod:`flv_ros.bags.launch_hook`; the
graph's plant waits for it (``wait_for_extra``) so the bag holds every tick from tick 0;
at the end the recorder is stopped with SIGINT and its exit status checked.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from flv_ros.bags.launch_hook import recorder_command, recorder_params
from flv_ros.bags.preflight import check_output_path
from flv_ros.ros.bringup import Graph

ROOT = Path(__file__).resolve().parents[2]
_next_domain = [int(os.environ.get("FLV_TEST_DOMAIN_BASE", "150")) + (os.getpid() % 40)]


def new_domain_id() -> int:
    """A ROS domain id not used before by this process (150..229)."""
    _next_domain[0] = 150 + (_next_domain[0] - 150 + 1) % 80
    return _next_domain[0]


def ros_env(domain_id: int, *, shm: bool = False, extra: Mapping[str, str] | None = None
            ) -> dict[str, str]:
    """Environment of an isolated ROS process (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``
    unless ``shm``; with its localhost-only discovery rmw_fastrtps still opens
    shared-memory ports)."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONUNBUFFERED"] = "1"
    env.pop("ROS_LOCALHOST_ONLY", None)
    if not shm:
        env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"
    env.update(extra or {})
    return env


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
