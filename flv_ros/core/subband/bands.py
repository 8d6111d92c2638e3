"""Frequency bands of the sub-band estimator and the rule that derives them from a modal table.

A :class:`Band` ``[lo, hi]`` holds one bending mode, ``0 < lo < nominal < hi``; the nominal
value is output while the band has never locked.  :func:`bands_from_table` widens the
tabulated range of each mode by a relative margin::

    lo_j = min_t omega_j(t) (1 - margin),   hi_j = max_t omega_j(t) (1 + margin),
    nominal_j = omega_j(t_0)

and, where two widened neighbours overlap, cuts both at the geometric mean of the adjacent
tabulated edges, ``sqrt(max_t omega_j * min_t omega_{j+1})``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from flv_ros.core.errors import InputError

__all__ = ["Band", "bands_from_table"]


@dataclass(frozen=True)
class Band:
    """Frequency band holding one bending mode.

    Parameters
    ----------
    lo, hi : float
        Band limits, rad/s, ``0 < lo < nominal < hi``.
    nominal : float
        Value output when the band has never locked, rad/s.
    """

    lo: float
    hi: float
    nominal: float

    def __post_init__(self) -> None:
        vals = (self.lo, self.hi, self.nominal)
        if not all(isinstance(v, (int, float, np.floating, np.integer)) for v in vals):
            raise InputError(f"band limits must be numbers, got {vals!r}", source="band")
        if not all(math.isfinite(float(v)) for v in vals):
            raise InputError(f"band limits must be finite, got {vals!r}", source="band")
        if not 0.0 < self.lo < self.nominal < self.hi:
            raise InputError(
                f"need 0 < lo < nominal < hi, got lo={self.lo:g}, nominal={self.nominal:g}, "
                f"hi={self.hi:g} rad/s",
                source="band",
            )
        object.__setattr__(self, "lo", float(self.lo))
        object.__setattr__(self, "hi", float(self.hi))
        object.__setattr__(self, "nominal", float(self.nominal))



def bands_from_table(
    times: Sequence[float] | np.ndarray,
    omega_table: Sequence[Sequence[float]] | np.ndarray,
    *,
    margin: float = 0.15,
) -> tuple[Band, ...]:
    """Bands from modal frequencies tabulated over flight time.

    Band ``j`` is ``[min_t omega_j (1 - margin), max_t omega_j (1 + margin)]`` with
    ``nominal = omega_j`` at the first time point (lift-off, where the estimator starts).
    Where two neighbouring widened bands overlap, both are cut at the geometric mean of
    the adjacent *tabulated* range edges, ``sqrt(max_t omega_j * min_t omega_{j+1})``, so
    each keeps its whole tabulated range and shares the margin.

    Parameters
    ----------
    times : array (n_times,)
        Flight-time points, s (strictly increasing).
    omega_table : array (n_times, n_modes)
        Modal frequencies, rad/s, ordered by mode at every time.
    margin : float
        Relative dispersion margin, ``0 <= margin < 1``.

    Raises
    ------
    InputError
        Shapes disagree, values are not finite/positive, modes are not ordered, or two
        tabulated ranges overlap (no band split can separate them).
    """
    t = np.asarray(times, dtype=float)
    w = np.asarray(omega_table, dtype=float)
    if w.ndim != 2 or t.ndim != 1 or w.shape[0] != t.size or t.size < 1 or w.shape[1] < 1:
        raise InputError(
            f"need times (n,) and omega_table (n, n_modes), got {t.shape} and {w.shape}",
            source="omega_table",
        )
    if not (np.all(np.isfinite(w)) and np.all(np.isfinite(t))):
        raise InputError("non-finite value in the modal table", source="omega_table")
    if np.any(w <= 0.0):
        raise InputError("modal frequencies must be positive", source="omega_table")
    if t.size > 1 and np.any(np.diff(t) <= 0.0):
        raise InputError("times must be strictly increasing", source="times")
    if not 0.0 <= margin < 1.0:
        raise InputError(f"margin must be in [0, 1), got {margin}", source="margin")
    wmin, wmax = w.min(axis=0), w.max(axis=0)
    lo = wmin * (1.0 - margin)
    hi = wmax * (1.0 + margin)
    if margin == 0.0:  # a band needs lo < nominal < hi
        lo, hi = wmin * (1.0 - 1e-6), wmax * (1.0 + 1e-6)
    for j in range(w.shape[1] - 1):
        if wmax[j] >= wmin[j + 1]:
            raise InputError(
                f"tabulated ranges of modes {j + 1} ({wmin[j]:g}..{wmax[j]:g} rad/s) and "
                f"{j + 2} ({wmin[j + 1]:g}..{wmax[j + 1]:g} rad/s) overlap",
                source="omega_table",
                key=f"mode {j + 1}",
            )
        if hi[j] > lo[j + 1]:
            cut = math.sqrt(wmax[j] * wmin[j + 1])
            hi[j] = cut
            lo[j + 1] = cut
    nominal = w[0]
    bands = []
    for j in range(w.shape[1]):
        nom = float(nominal[j])
        # a constant tabulated frequency with a split edge on it cannot happen (strict
        # ordering above); keep nominal strictly inside for margin > 0
        bands.append(Band(float(lo[j]), float(hi[j]), nom))
    return tuple(bands)
