"""Small shared helpers of the core tests."""

from __future__ import annotations

from pathlib import Path

import yaml

from flv_ros.core.scenario import default_scenario_path
from flv_ros.core.vehicle import default_vehicle_path


def vehicle_dict() -> dict:
    return yaml.safe_load(default_vehicle_path().read_text())


def scenario_dict() -> dict:
    return yaml.safe_load(default_scenario_path().read_text())


def write_yaml(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path

