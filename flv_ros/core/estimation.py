"""Estimation stage: the sub-band estimators of both planes behind an input guard.

Every tick the stage is given the INS sample the consumer holds for that tick (or
``None`` when none arrived).  An accepted sample (:mod:`flv_ros.core.input_guard`)
feeds each plane's :class:`~flv_ros.core.estimator.SubbandEstimator`; a missing or
rejected one feeds NaN, which the estimator rejects while its sample clock advances
(the demodulator phases stay aligned with time and adaptation is frozen), so the
estimates are held and re-acquire when samples return.  The offline loop and the ROS
estimator node both use this class, so they agree sample for sample.
"""

from __future__ import annotations

from flv_ros.core.estimator import EstimatorOutput, SubbandEstimator, bands_from_table
from flv_ros.core.input_guard import InputGuard
from flv_ros.core.ins import InsSample
from flv_ros.core.vehicle import PLANES, Vehicle

NAN = float("nan")


class EstimationStage:
    """Two planes of frequency estimation, one call per tick.

    Parameters
    ----------
    vehicle:
        Gives the bands (modal frequency table, widened by the default margin).
    rate_hz:
        Sample rate (Hz).
    estimators:
        The two planes' estimators, when not the default ones (a campaign replay flies
        the Monte Carlo's, :mod:`flv_ros.core.mc_replay`).
    """

    def __init__(self, vehicle: Vehicle, rate_hz: float,
                 estimators: list[SubbandEstimator] | None = None):
        self.estimators = estimators if estimators is not None else [
            SubbandEstimator(bands_from_table(vehicle.times, vehicle.modal_omega(p)), fs=rate_hz)
            for p in PLANES
        ]
        self.guard = InputGuard(n_values=2)
        self.outputs: list[EstimatorOutput] | None = None

    def update(self, sample: InsSample | None, *, k: int) -> list[EstimatorOutput]:
        """Estimates after tick ``k`` given the sample held for it (or ``None``)."""
        ok = False
        if sample is not None:
            ok = self.guard.check(sample.k, [float(v) for v in sample.rate], k_expected=k) == ""
        else:
            self.guard.rejected["missing"] += 1
        if ok:
            self.outputs = [est.update(float(sample.rate[p])) for p, est in
                            enumerate(self.estimators)]
        else:
            self.outputs = [est.update(NAN) for est in self.estimators]
        return self.outputs

    @property
    def counters(self) -> dict[str, int]:
        """Rejected samples by reason (``missing``, ``nonfinite``, ``stale``, ...)."""
        return dict(self.guard.rejected)
