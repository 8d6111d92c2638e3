"""Proposed vibration control (DESIGN §4): one package, one purpose per module.

* :mod:`~flv_ros.core.vibration.design` -- the law, the choice of its gains, the tuning
  (:class:`ProposedDesign`);
* :mod:`~flv_ros.core.vibration.gains` -- the joint gain solve and its cache;
* :mod:`~flv_ros.core.vibration.runtime` -- the streaming control (:class:`ProposedPlane`,
  :func:`proposed_tick` on a :class:`ProposedState`, scalar plane or batch);
* :mod:`~flv_ros.core.vibration.lti` -- frozen-omega_hat realisations for the analysis.

The frequency the components act at is the estimator's (the tracker,
:mod:`flv_ros.core.subband.tracker`).  The shared filter formulas (biquad response,
high-pass, servo response) are in :mod:`flv_ros.core.filters`.
"""

from flv_ros.core.filters import biquad_response, butter_highpass2, servo_response
from flv_ros.core.vibration.design import DEFAULT_DESIGN, N_MODES, ProposedDesign
from flv_ros.core.vibration.gains import (
    GainCache,
    ModelArrays,
    autopilot_damping_v,
    cached_gains,
    crossover_correction,
    desired_feedback_v,
    gain_stages,
    plane_gains_v,
    rigid_reaction_v,
    target_zeta_v,
)
from flv_ros.core.vibration.lti import (
    component_response,
    fixed_frame_realization,
    fixed_frame_realization_stages,
)
from flv_ros.core.vibration.runtime import (
    ProposedPlane,
    ProposedState,
    proposed_tick,
)

__all__ = [
    "DEFAULT_DESIGN", "N_MODES", "GainCache", "ModelArrays", "ProposedDesign",
    "ProposedPlane", "ProposedState", "autopilot_damping_v", "biquad_response",
    "butter_highpass2", "cached_gains", "component_response", "crossover_correction",
    "desired_feedback_v", "fixed_frame_realization", "fixed_frame_realization_stages",
    "gain_stages", "plane_gains_v", "proposed_tick", "rigid_reaction_v", "servo_response",
    "target_zeta_v",
]
