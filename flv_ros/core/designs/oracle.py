r"""``oracle``: the proposed control given the plant's true modal frequencies.

The upper bound of what better frequency estimation can buy: the proposed law
(:mod:`flv_ros.core.vibration`) is fed, instead of the estimator's output, an estimate
whose omega_hat is the plant's true omega_j at the current flight time (the vehicle table
with the scenario's modal-frequency faults applied, :func:`flv_ros.core.plant.
apply_plant_faults`), locked from the first tick, band SNR infinite.  The proposed law's
frequency machinery that only exists to correct estimation errors is switched off
(:data:`ORACLE_DESIGN`: no first-lock refinement, no frequency-locked loop, no ratio
filter), so omega_used = omega exactly; every other parameter (target damping, gains,
fade-in) is the proposed one.  Linearised at frozen time, oracle and proposed are the
same loop (proposed at the correct estimates).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from flv_ros.core.plant import apply_plant_faults
from flv_ros.core.scenario import Scenario
from flv_ros.core.vehicle import PLANES, VehicleState
from flv_ros.core.vibration import DEFAULT_DESIGN

ORACLE_DESIGN = replace(DEFAULT_DESIGN, refine_window_s=0.0, fll_bandwidth_ratio=0.0,
                        ratio_tau_s=0.0)
_LOCK = np.ones(3, dtype=bool)
_SNR = np.full(3, np.inf)


class TrueEstimate:
    """An estimator output carrying the plant's true frequencies (locked, SNR inf)."""

    __slots__ = ("omega_hat",)
    lock = _LOCK
    snr_db = _SNR

    def __init__(self, omega_hat: np.ndarray):
        self.omega_hat = omega_hat


def true_estimates(state: VehicleState, scenario: Scenario, t: float
                   ) -> tuple[TrueEstimate, TrueEstimate]:
    """(pitch, yaw) estimates at scenario time ``t`` of the frozen-time ``state``."""
    s = apply_plant_faults(state, scenario.faults, t)
    return tuple(TrueEstimate(np.array(s.plane(p).omega, dtype=float)) for p in PLANES)
