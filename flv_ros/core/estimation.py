"""Estimation stage: the sub-band estimators and frequency trackers of both planes behind an
input guard.

Every tick the stage is given the INS sample the consumer holds for that tick (or
``None`` when none arrived).  An accepted sample (:mod:`flv_ros.core.input_guard`)
feeds each plane's :class:`~flv_ros.core.estimator.SubbandEstimator`; a missing or
rejected one feeds NaN, which the estimator rejects while its sample clock advances
(the demodulator phases stay aligned with time and adaptation is frozen), so the
estimates are held and re-acquire when samples return.

Each plane's sub-band output then feeds its frequency tracker
(:mod:`flv_ros.core.subband.tracker`) with the rate (the last accepted one while the
input is missing or rejected, as the controller holds its measurement; nothing before
the first accepted sample) and the model's modal frequencies of the current schedule
block (the vehicle at ``scenario.flight_time(b N dt)`` for block b of N =
round(model_update_s / dt) ticks, the controller's refresh).  The stage's output is the
tracked estimate: ``omega_hat`` = omega_track, ``omega_subband`` = the sub-band's
omega_hat, ``acquired`` (:class:`~flv_ros.core.estimator.EstimatorOutput`).  The offline
loop and the ROS estimator node both use this class, so they agree sample for sample.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from flv_ros.core.estimator import EstimatorOutput, SubbandEstimator, bands_from_table
from flv_ros.core.input_guard import InputGuard
from flv_ros.core.ins import InsSample
from flv_ros.core.scenario import Scenario
from flv_ros.core.subband.tracker import DEFAULT_TRACKER, TrackerDesign, TrackerState, track_tick
from flv_ros.core.vehicle import PLANES, Vehicle

NAN = float("nan")


def subband_estimators(vehicle: Vehicle, rate_hz: float) -> list[SubbandEstimator]:
    """One sub-band estimator per plane, bands from the vehicle's modal table."""
    return [SubbandEstimator(bands_from_table(vehicle.times, vehicle.modal_omega(p)), fs=rate_hz)
            for p in PLANES]


class EstimationStage:
    """Two planes of frequency estimation and tracking, one call per tick.

    Parameters
    ----------
    vehicle:
        Gives the bands (modal frequency table, widened by the default margin) and the
        trackers' nominal schedule.
    scenario:
        Gives the flight time of a tick and the model refresh period.
    rate_hz:
        Sample rate (Hz).
    estimators:
        The two planes' estimators, when not the default ones (a campaign replay flies
        the Monte Carlo's, :mod:`flv_ros.core.mc_replay`).
    tracker:
        The trackers' tuning.
    """

    def __init__(self, vehicle: Vehicle, scenario: Scenario, rate_hz: float,
                 estimators: list[SubbandEstimator] | None = None,
                 tracker: TrackerDesign = DEFAULT_TRACKER):
        self.estimators = (estimators if estimators is not None
                           else subband_estimators(vehicle, rate_hz))
        self.vehicle = vehicle
        self.scenario = scenario
        self.dt = 1.0 / rate_hz
        self.update_every = max(1, int(round(scenario.model_update_s * rate_hz)))
        self.tracker = TrackerState(tracker, self.dt, lead=(len(PLANES),))  # (2, 3)
        self._block = -1
        self._rate: np.ndarray | None = None  # the last accepted rate (pitch, yaw)
        self.guard = InputGuard(n_values=2)
        self.outputs: list[EstimatorOutput] | None = None
        self._raw: list[Any] = [None] * len(self.estimators)  # the sub-band outputs stacked
        self._raw_stacked: tuple[np.ndarray, ...] = ()

    def update(self, sample: InsSample | None, *, k: int) -> list[EstimatorOutput]:
        """Tracked estimates after tick ``k`` given the sample held for it (or ``None``)."""
        ok = False
        if sample is not None:
            rate = sample.floats()[:2]
            ok = self.guard.check(sample.k, rate, k_expected=k) == ""
        else:
            self.guard.rejected["missing"] += 1
        if ok:
            self._rate = np.array(rate)
            raw = [est.update(r) for r, est in zip(rate, self.estimators, strict=True)]
        else:
            raw = [est.update(NAN) for est in self.estimators]
        if k // self.update_every != self._block:
            self._schedule(k)
        w_hat, lock, snr = self._stacked(raw)
        if self._rate is None:  # no sample accepted yet: nothing to track
            omega = w_hat.copy()
            acquired = np.zeros(omega.shape, dtype=bool)
        else:  # both planes in one (2, 3) call: per element the per-plane arithmetic
            omega, acquired = track_tick(self.tracker, self._rate, w_hat, lock, snr)
        omega.flags.writeable = acquired.flags.writeable = False  # as the sub-band's
        # built directly: dataclasses.replace re-reads every field's definition
        self.outputs = [EstimatorOutput(omega[p], o.amplitude, o.lock, o.snr_db, o.rejected,
                                        o.omega_hat, acquired[p]) for p, o in enumerate(raw)]
        return self.outputs

    def _stacked(self, raw: list[EstimatorOutput]) -> tuple[np.ndarray, ...]:
        """The planes' sub-band (omega_hat, lock, snr_db) as (2, 3) arrays, built again only
        when an output changed (a sub-band output is the same object between its
        decimation instants)."""
        if any(a is not b for a, b in zip(raw, self._raw, strict=True)):
            self._raw = raw
            self._raw_stacked = (np.array([o.omega_hat for o in raw]),
                                 np.array([o.lock for o in raw]),
                                 np.array([o.snr_db for o in raw]))
        return self._raw_stacked

    def _schedule(self, k: int) -> None:
        """The trackers' nominal frequencies (2, 3) of tick ``k``'s schedule block."""
        self._block = block = k // self.update_every
        state = self.vehicle.at(self.scenario.flight_time(block * self.update_every * self.dt))
        self.tracker.set_nominal(np.array([state.plane(name).omega for name in PLANES],
                                          dtype=float))

    @property
    def counters(self) -> dict[str, int]:
        """Rejected samples by reason (``missing``, ``nonfinite``, ``stale``, ...)."""
        return dict(self.guard.rejected)
