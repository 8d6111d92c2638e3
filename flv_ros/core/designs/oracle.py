r"""``oracle``: the proposed control given the plant's true modal frequencies.

The upper bound of what better frequency estimation can buy: the proposed law
(:mod:`flv_ros.core.vibration`) is fed, instead of the estimator's output, an estimate
whose omega_hat is the plant's true omega_j at the current flight time (the vehicle table
with the scenario's modal-frequency faults applied, :func:`flv_ros.core.plant.
apply_plant_faults`), locked from the first tick, band SNR infinite, through the
estimator's tracker (:mod:`flv_ros.core.subband.tracker`) with the machinery that only
exists to correct estimation errors switched off (:data:`ORACLE_TRACKER`: no first-lock
periodogram, no frequency-locked loop, no ratio filter), so omega_used = omega (to the
rounding of r omega_nom); the control's tuning (target damping, gains, fade-in) is the
proposed one (:data:`ORACLE_DESIGN`).  Linearised at frozen time, oracle and proposed are the
same loop (proposed at the correct estimates).
"""

from __future__ import annotations

import numpy as np

from flv_ros.core.plant import apply_plant_faults
from flv_ros.core.scenario import Scenario
from flv_ros.core.subband.tracker import TrackerDesign
from flv_ros.core.vehicle import PLANES, VehicleState
from flv_ros.core.vibration import DEFAULT_DESIGN

ORACLE_DESIGN = DEFAULT_DESIGN
ORACLE_TRACKER = TrackerDesign(refine_window_s=0.0, fll_bandwidth_ratio=0.0, ratio_tau_s=0.0)
_LOCK = np.ones(3, dtype=bool)
_SNR = np.full(3, np.inf)


class TrueEstimate:
    """An estimator output carrying the plant's true frequencies (locked, SNR inf), and
    once tracked, the tracked frequency (``omega_hat``) with its ``acquired`` flags."""

    __slots__ = ("acquired", "omega_hat")
    lock = _LOCK
    snr_db = _SNR

    def __init__(self, omega_hat: np.ndarray, acquired: np.ndarray | None = None):
        self.omega_hat = omega_hat
        self.acquired = acquired


def true_estimates(state: VehicleState, scenario: Scenario, t: float
                   ) -> tuple[TrueEstimate, TrueEstimate]:
    """(pitch, yaw) estimates at scenario time ``t`` of the frozen-time ``state``."""
    s = apply_plant_faults(state, scenario.faults, t)
    return tuple(TrueEstimate(np.array(s.plane(p).omega, dtype=float)) for p in PLANES)
