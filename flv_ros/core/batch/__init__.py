"""Batched closed loop (many runs and control modes at once), for the Monte Carlo.

* :mod:`~flv_ros.core.batch.loop` -- :func:`simulate_batch`, the loop composed of
* :mod:`~flv_ros.core.batch.vehicle` -- per-run vehicle tables and the plant kernel,
* :mod:`~flv_ros.core.batch.kernels` -- noise, INS, wind, notch and proposed kernels,
* :mod:`~flv_ros.core.batch.designs` -- the oracle, classical and robust baselines,
* :mod:`~flv_ros.core.batch.estimator` -- the sub-band estimator's steps 1-4.
"""

from flv_ros.core.batch.estimator import (
    BatchEstimator,
    short_window_config,
    short_window_estimator,
)
from flv_ros.core.batch.loop import (
    DEFAULT_MODES,
    ESTIMATOR_MODES,
    MODES,
    BatchResult,
    simulate_batch,
)
from flv_ros.core.batch.vehicle import BatchPlant, BatchVehicle
from flv_ros.core.noise import NOISE_BLOCK as BLOCK

__all__ = ["BLOCK", "DEFAULT_MODES", "ESTIMATOR_MODES", "MODES", "BatchEstimator", "BatchPlant",
           "BatchResult", "BatchVehicle", "short_window_config", "short_window_estimator",
           "simulate_batch"]
