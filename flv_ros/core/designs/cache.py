"""Cache of synthesised designs, keyed by the vehicle's content hash.

Directory: ``$FLV_ROS_CACHE`` or ``~/.cache/flv_ros`` (never inside the package).  The key
is the SHA-256 of the vehicle's numbers (the flight-time table, servo, autopilot design
point), the design kind, its procedure version and the loop rate, so a changed vehicle
file (numbers, not comments) is synthesised again.  Entries are JSON, written to a
temporary name and renamed.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from dataclasses import astuple
from pathlib import Path
from typing import Any

import numpy as np

from flv_ros.core.vehicle import Vehicle


def cache_dir() -> Path:
    """The cache directory (module docstring)."""
    env = os.environ.get("FLV_ROS_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "flv_ros"


def vehicle_hash(vehicle: Vehicle) -> str:
    """SHA-256 of the vehicle's numbers."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(vehicle.times, dtype=float).tobytes())
    h.update(np.ascontiguousarray(vehicle._table, dtype=float).tobytes())
    h.update(np.asarray(astuple(vehicle.servo) + (vehicle.crossover_rad_s,
                                                  vehicle.phase_margin_deg), float).tobytes())
    return h.hexdigest()


def cached(kind: str, version: int, vehicle: Vehicle, rate_hz: float,
           compute: Callable[[], Any]) -> Any:
    """The JSON-able result of ``compute()`` for this vehicle, from the cache if present."""
    key = f"{kind}-v{version}-{vehicle_hash(vehicle)[:24]}-{rate_hz:g}Hz.json"
    path = cache_dir() / key
    if path.is_file():
        try:
            return json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            pass  # unreadable entry: synthesise again
    value = compute()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(value), encoding="utf-8")
        tmp.replace(path)
    except OSError:
        pass  # a read-only home: no cache, the result is still returned
    return value
