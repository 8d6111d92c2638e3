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


def estimate_as_v2(d):
    """A current ``/flv/estimator/modes`` data array as layout version 2 wrote it (t, then
    omega_hat (the sub-band's), amplitude, snr_db, lock per plane)."""
    import numpy as np

    from flv_ros import wire as m

    a = np.asarray(d, dtype=float)[m.ESTIMATE_OFFSET:].reshape(2, m.NF_ESTIMATE)
    return np.concatenate([np.asarray(d, dtype=float)[:1], np.concatenate(
        [a[:, m.estimate_slice(q)] for q in ("omega_subband", "amplitude", "snr_db", "lock")],
        axis=1).ravel()])


def estimate_read_as_v2(d):
    """What a version-2 bag's estimate (:func:`estimate_as_v2` of ``d``) reads as today:
    omega_hat and omega_subband the sub-band's, acquired 0."""
    from flv_ros.wire import legacy

    return legacy.v2_estimate_to_current(estimate_as_v2(d))
