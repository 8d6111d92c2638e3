"""Input guard: which INS samples may reach the estimator and the controller.

A sample is *accepted* when its values are finite and its tick advances:
``k_last < k <= k_expected + future_ticks``, where ``k_expected`` is the tick the
consumer is at.  Otherwise it is *rejected* with a reason, counted, and never reaches
the estimator's or controller's state:

* ``nonfinite`` -- NaN or Inf in a field;
* ``stale``     -- tick not newer than the last accepted one (stuck sensor, replay of
  old samples, duplicated or out-of-order delivery);
* ``future``    -- tick further ahead than ``future_ticks`` (clock error, forged stamp);
* ``shape``     -- wrong number of values (foreign publisher).

``accepted`` and ``rejected`` count the samples; ``age(k_now)`` is the number of ticks
since the last accepted sample, counted in sample ticks.  The controller decides when it
degrades on its own count of loop ticks since an accepted sample
(:mod:`flv_ros.core.controller`).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field

REASONS = ("nonfinite", "stale", "future", "shape")


@dataclass
class InputGuard:
    """Stateful acceptance test of a sample stream (see module docstring)."""

    n_values: int = 2
    future_ticks: int = 2
    last_k: int = -1
    rejected: Counter = field(default_factory=Counter)
    accepted: int = 0

    def check(self, k: int, values: Sequence[float], *, k_expected: int | None = None) -> str:
        """Return ``""`` when the sample is accepted, else the rejection reason."""
        reason = ""
        if len(values) != self.n_values:
            reason = "shape"
        else:
            isfinite = math.isfinite
            for v in values:  # a plain loop: cheaper than all() over a generator per tick
                if not isfinite(v):
                    reason = "nonfinite"
                    break
            else:
                if k <= self.last_k:
                    reason = "stale"
                elif k_expected is not None and k > k_expected + self.future_ticks:
                    reason = "future"
        if reason:
            self.rejected[reason] += 1
            return reason
        self.last_k = k
        self.accepted += 1
        return ""

    def age(self, k_now: int) -> int:
        """Ticks since the last accepted sample (a large number if none yet)."""
        return k_now - self.last_k if self.last_k >= 0 else k_now + 1

    @property
    def total_rejected(self) -> int:
        return sum(self.rejected.values())
