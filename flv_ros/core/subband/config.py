"""Tuning of the sub-band estimator: one frozen, validated dataclass.

:class:`EstimatorConfig` holds every option of
:class:`~flv_ros.core.subband.estimator.SubbandEstimator` besides its bands and sample
rate (the steps are those of :mod:`flv_ros.core.estimator`).  An invalid value raises
:class:`~flv_ros.core.errors.InputError` naming the field, when the config is built; the
checks that need the bands or the sample rate (high-pass corner, Nyquist) are the
estimator's.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from flv_ros.core.errors import InputError
from flv_ros.core.subband.lock import FILL_PENALTY_DB

__all__ = ["DEFAULT_CONFIG", "EstimatorConfig"]


@dataclass(frozen=True)
class EstimatorConfig:
    """Options of the sub-band estimator (steps of :mod:`flv_ros.core.estimator`).

    Attributes
    ----------
    window : float
        Estimation window of the predictor sums, s.
    lock_tw : float
        Time-bandwidth product ``T W_b`` of the lock window (``T`` >= ``window``).
    lock_on_db, lock_off_db : float
        Band-SNR thresholds (dB) to acquire and to keep lock.
    highpass : float or None
        High-pass corner, rad/s; ``None``: ``0.5 * min(lo)``; ``0``: no high-pass.
    passband_margin : float
        Channel low-pass cut-off relative to the band half-width, minus one.
    filter_order : int
        Order of the channel low-pass (Butterworth, even).
    decimation : int or None
        Decimation factor ``D``; ``None``: from the widest channel (step 2).
    grid : float
        DFT grid spacing of the channel centres, rad/s.
    max_phase : float
        Largest predictor phase ``W tau`` allowed when choosing the lag, rad.
    fill_penalty_db : float
        Lock-threshold raise per decade of missing lock-window fill after a reset, dB.
    long_lags, long_windows : tuple of float
        Lags and maximum windows of the long-lag levels (step 3b), s.
    change_sigma : float
        Change-detector threshold (step 3b), standard deviations.
    annihilate : int
        FIR zeros on this many slowest decimated pole pairs ahead of the predictor
        (step 2b; 0: off).
    cancel : bool
        Neighbour cancellation (step 2b).
    fast : bool
        Fast onset path (step 6); needs ``cancel``.
    fast_tw : float
        Boxcar length of the fast channel times the band half-width (time-bandwidth).
    fast_window : float
        Sliding window of the fast sums, s.
    fast_jump_db, fast_on_db, fast_use_db : float
        Rise over the noise floor and fast band SNR (lag coherence) to acquire; band SNR
        over the noise floor to output the fast estimate, dB.
    fast_delay, fast_floor : float
        Delay and time constant of the noise-floor reference, s.
    fast_comb : float
        Largest comb lag of the fast path's rigid-body removal, s.
    fast_agree, fast_agree_tol : float
        Hand-over test to the main path: agreement time (s) and relative tolerance.
    reference : {None, "arx"}
        Input-output (actuator-referenced) estimate, step 7: ``None`` ignores ``delta``;
        ``"arx"`` fits ``z[m] = a z[m-1] + sum_k b_k u[m-d-k]`` per band by exponentially
        weighted least squares.
    reference_inputs : int
        Number of input taps ``n_b`` of the per-band model (step 7).
    reference_delay : int
        First input lag ``d`` (decimated samples; 1: the plant's transport delay and
        servo put the response of ``u`` at least one decimated sample later).
    reference_memory : float
        Time constant of the forgetting factor of the input-output fit, s.
    reference_max_sigma : float
        Gate of the input-output estimate: its predicted standard deviation relative to
        the band centre (step 7).
    """

    window: float = 0.5
    lock_tw: float = 25.0
    lock_on_db: float = 9.0
    lock_off_db: float = 4.0
    highpass: float | None = None
    passband_margin: float = 0.25
    filter_order: int = 4
    decimation: int | None = None
    grid: float = 0.5
    max_phase: float = 2.2
    fill_penalty_db: float = FILL_PENALTY_DB
    long_lags: Sequence[float] = (0.5, 1.5)
    long_windows: Sequence[float] = (1.5, 4.0)
    change_sigma: float = 4.5
    annihilate: int = 0
    cancel: bool = True
    fast: bool = True
    fast_tw: float = 1.4
    fast_window: float = 0.11
    fast_jump_db: float = 15.0
    fast_on_db: float = 8.0
    fast_use_db: float = 30.0
    fast_delay: float = 0.6
    fast_floor: float = 2.0
    fast_comb: float = 0.088
    fast_agree: float = 0.22
    fast_agree_tol: float = 0.01
    reference: str | None = None
    reference_inputs: int = 3
    reference_delay: int = 1
    reference_memory: float = 2.0
    reference_max_sigma: float = 0.01

    def __post_init__(self) -> None:
        def bad(field: str, message: str) -> InputError:
            return InputError(message, source=field)

        if not self.window > 0.0:
            raise bad("window", "need window > 0")
        if not self.lock_tw > 0.0:
            raise bad("lock_tw", "need lock_tw > 0")
        if self.lock_off_db > self.lock_on_db:
            raise bad("lock_off_db", "need lock_off_db <= lock_on_db")
        if self.filter_order < 2 or self.filter_order % 2:
            raise bad("filter_order", "filter_order must be even and >= 2")
        if self.decimation is not None and int(self.decimation) < 1:
            raise bad("decimation", "decimation must be >= 1")
        if self.grid <= 0:
            raise bad("grid", "grid must be positive")
        lags = tuple(float(v) for v in self.long_lags)
        windows = tuple(float(v) for v in self.long_windows)
        if len(lags) != len(windows) or not all(v > 0 for v in lags + windows):
            raise bad("long_lags",
                      "long_lags and long_windows need equal lengths and positive values")
        object.__setattr__(self, "long_lags", lags)
        object.__setattr__(self, "long_windows", windows)
        if not self.change_sigma > 0:
            raise bad("change_sigma", "need change_sigma > 0")
        if self.annihilate not in (0, 1, 2):
            raise bad("annihilate", "annihilate must be 0, 1 or 2")
        if not (self.fast_tw > 0 and self.fast_window > 0 and self.fast_delay > 0
                and self.fast_floor > 0):
            raise bad("fast_tw", "fast_tw, fast_window, fast_delay and fast_floor must be "
                      "positive")
        if not (self.fast_comb > 0 and self.fast_agree > 0 and self.fast_agree_tol > 0):
            raise bad("fast_comb", "need fast_comb, fast_agree and fast_agree_tol > 0")
        if self.reference not in (None, "arx"):
            raise bad("reference", "reference must be None or 'arx'")
        if not (isinstance(self.reference_inputs, int) and self.reference_inputs >= 1):
            raise bad("reference_inputs", "need reference_inputs >= 1")
        if not (isinstance(self.reference_delay, int) and self.reference_delay >= 0):
            raise bad("reference_delay", "need reference_delay >= 0")
        if not self.reference_memory > 0:
            raise bad("reference_memory", "need reference_memory > 0")
        if not self.reference_max_sigma > 0:
            raise bad("reference_max_sigma", "need reference_max_sigma > 0")

    def with_options(self, **options: Any) -> EstimatorConfig:
        """A copy with the given fields replaced (an unknown name is an input error)."""
        names = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(options) - names)
        if unknown:
            raise InputError(f"unknown estimator option {unknown[0]!r}", source=unknown[0])
        return dataclasses.replace(self, **options)


DEFAULT_CONFIG = EstimatorConfig()
