"""What a bag stores about its run, so that the bag alone reproduces it.

Stored twice:

* in ``metadata.yaml`` ``custom_data`` (keys ``flv_ros.*``, all strings), which
  ``ros2 bag info`` shows, and
* as the first message of the bag on :data:`RUN_INFO_TOPIC` (``std_msgs/msg/String``,
  JSON of the same mapping), which survives a killed recorder (``metadata.yaml`` is only
  written at shutdown) and is what ``flv-ros bag recover`` restores ``custom_data`` from.

Keys: ``version`` (flv_ros), ``git_commit``, ``vehicle_file`` / ``vehicle_yaml`` (the
file's full text), ``scenario_file`` / ``scenario_yaml``, ``vibration_control``,
``timing_mode``, ``rate_hz``, ``duration_s`` (empty: the scenario's), ``parameters``
(the graph's parameter YAML files, concatenated with ``# file:`` headers),
``recorder`` (JSON of the recorder's own parameters), ``format`` (``"1"``).
"""

from __future__ import annotations

import json
import subprocess
from collections.abc import Mapping, Sequence
from pathlib import Path

import yaml
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from flv_ros import __version__
from flv_ros.core.errors import InputError
from flv_ros.core.scenario import Scenario, check_window, default_scenario_path, parse_scenario
from flv_ros.core.vehicle import Vehicle, default_vehicle_path

PREFIX = "flv_ros."
RUN_INFO_TOPIC = "/flv/recorder/run_info"
RUN_INFO_TYPE = "std_msgs/msg/String"
# offered as latched (reliable, transient local, depth 1), so `ros2 bag play` latches it
RUN_INFO_QOS = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE,
                   QosDurability.TRANSIENT_LOCAL, QosTime(0, 0), QosTime(0, 0),
                   QosLiveliness.AUTOMATIC, QosTime(0, 0), False)
FORMAT = "1"


def git_commit() -> str:
    """The source tree's commit (``+dirty`` if modified), or ``""`` outside a checkout."""
    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"],
                              capture_output=True, text=True, timeout=5, check=True)
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "-uno"],
                               capture_output=True, text=True, timeout=5, check=True)
    except (OSError, subprocess.SubprocessError):
        return ""
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def _read(path: str | Path, what: str) -> str:
    try:
        return Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot read {what}: {exc.strerror or exc}", source=str(path)) from None


def collect(
    *,
    vehicle_file: str = "",
    scenario_file: str = "",
    vibration_control: str = "",
    timing_mode: str = "",
    rate_hz: float | None = None,
    duration_s: float | None = None,
    params_files: Sequence[str] = (),
    recorder: Mapping[str, object] | None = None,
) -> dict[str, str]:
    """The run-info mapping (unprefixed keys, string values) of a run.

    Empty ``vehicle_file``/``scenario_file`` mean the packaged defaults.

    Raises
    ------
    InputError
        If a named file cannot be read.
    """
    vpath = Path(vehicle_file) if vehicle_file else default_vehicle_path()
    spath = Path(scenario_file) if scenario_file else default_scenario_path()
    params = []
    for f in params_files:
        params.append(f"# file: {f}\n{_read(f, 'parameter file')}")
    return {
        "format": FORMAT,
        "version": __version__,
        "git_commit": git_commit(),
        "vehicle_file": str(vpath),
        "vehicle_yaml": _read(vpath, "vehicle file"),
        "scenario_file": str(spath),
        "scenario_yaml": _read(spath, "scenario file"),
        "vibration_control": str(vibration_control),
        "timing_mode": str(timing_mode),
        "rate_hz": "" if rate_hz is None else repr(float(rate_hz)),
        "duration_s": "" if duration_s is None else repr(float(duration_s)),
        "parameters": "\n".join(params),
        "recorder": json.dumps(dict(recorder or {}), sort_keys=True, default=str),
    }


def to_custom_data(info: Mapping[str, str]) -> dict[str, str]:
    """``custom_data`` entries (prefixed keys)."""
    return {PREFIX + k: str(v) for k, v in info.items()}


def from_custom_data(custom: Mapping[str, str] | None) -> dict[str, str]:
    """Run info from ``custom_data`` (empty if the bag has none)."""
    return {k[len(PREFIX):]: v for k, v in (custom or {}).items() if k.startswith(PREFIX)}


def to_json(info: Mapping[str, str]) -> str:
    return json.dumps(dict(info), sort_keys=True)


def from_json(text: str, *, source: str) -> dict[str, str]:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"run info is not JSON ({exc})", source=source) from None
    if not isinstance(data, dict):
        raise InputError("run info is not a mapping", source=source)
    return {str(k): str(v) for k, v in data.items()}


def vehicle_and_scenario(info: Mapping[str, str], *, source: str) -> tuple[Vehicle, Scenario]:
    """The run's vehicle and scenario, rebuilt from the stored file texts.

    The stored ``duration_s`` (if any) overrides the scenario's.

    Raises
    ------
    InputError
        If the bag holds no run info or the stored files do not parse.
    """
    if not info.get("vehicle_yaml") or not info.get("scenario_yaml"):
        raise InputError("the bag holds no flv_ros run info (vehicle and scenario); was it "
                         "recorded by the flv_ros recorder?", source=source)
    vsrc = f"{source}:vehicle({info.get('vehicle_file', '')})"
    ssrc = f"{source}:scenario({info.get('scenario_file', '')})"
    try:
        vdata = yaml.safe_load(info["vehicle_yaml"])
        sdata = yaml.safe_load(info["scenario_yaml"])
    except yaml.YAMLError as exc:
        raise InputError(f"stored vehicle/scenario YAML does not parse ({exc})",
                         source=source) from None
    vehicle = Vehicle(vdata, source=vsrc)
    scenario = parse_scenario(sdata, source=ssrc, vehicle=vehicle)
    dur = info.get("duration_s", "")
    if dur:
        scenario = scenario.with_overrides(duration_s=float(dur))
        check_window(scenario, vehicle)
    return vehicle, scenario
