"""Comparison estimators of the bending frequencies (DESIGN §3 "anchors to beat").

Every one takes the bands of :class:`flv_ros.core.estimator.SubbandEstimator`, streams
sample by sample (``update(q) -> EstimatorOutput``) and holds its estimates inside the
bands, so the comparison is on the estimation principle:

* :class:`FullbandRLSEstimator`, :class:`IpDFTEstimator` -- :mod:`.classic`;
* :class:`ANFCascadeEstimator` -- adaptive-notch-filter cascade, :mod:`.anf`;
* :class:`ESPRITEstimator` -- sliding-window subspace (ESPRIT), :mod:`.esprit`;
* :class:`FFTPeakTracker` -- windowed-FFT peak tracker of the PX4 / ArduPilot kind,
  :mod:`.fft_tracker`;

and what they share (input checks, high-pass, output state, the Hann-window buffer) is in
:mod:`.common`.
"""

from flv_ros.core.reference_estimators.anf import ANFCascadeEstimator
from flv_ros.core.reference_estimators.classic import (
    FullbandRLSEstimator,
    IpDFTEstimator,
    hann_three_bin_delta,
)
from flv_ros.core.reference_estimators.esprit import ESPRITEstimator, esprit_poles
from flv_ros.core.reference_estimators.fft_tracker import FFTPeakTracker

__all__ = ["ANFCascadeEstimator", "ESPRITEstimator", "FFTPeakTracker",
           "FullbandRLSEstimator", "IpDFTEstimator", "esprit_poles", "hann_three_bin_delta"]
