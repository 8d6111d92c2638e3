"""The bound L of the L1 check, per flight-time point (``data/freq_error_bound.yaml``).

The L1 check (:mod:`flv_ros.core.analysis`) closes the loop at a frozen flight time t_k
over the error of the frequency the proposed control acts at,

    eps_j = omega_used_j / omega_j - 1,        |eps_j| <= L_j(t_k),

so the uncertainty it needs is the error the controller makes *near t_k*, not the worst
error anywhere in flight.  ``flv-ros bound`` measures it (:mod:`flv_ros.tools.bound_cmd`):
per point the max |eps_j| from ``ACQUISITION_S`` after mode j's component came on, over

* the frozen-time scenario at t_k,
* the time-varying runs over the two flight segments [t_(k-1), t_k] and [t_k, t_(k+1)]
  (moving frequencies: the tracking lag of the FLL is in them),
* the whole-flight run over those two segments (the controller tracking since lift-off),
* the default scenario when it passes through t_k,

each for seeds 0..N-1 and both planes.  The stated bound is that max rounded up by
:func:`round_up_bound`: the next half percent at least 0.4 percentage points above it.

Between table points ``at(t)`` returns the elementwise max of the two neighbours; outside
the table (or for a mode no run measured at a point) the max over the whole table, the
pooled bound.  The table is measured on the packaged vehicle and the current controller:
re-measure it (``flv-ros bound --seeds 20 --write FILE``) when either changes.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flv_ros.core.config import Reader, load_yaml_mapping, packaged_data

MARGIN_ABOVE_MAX = 0.004  # L is at least 0.4 percentage points above the measured max
ROUND_TO = 0.005  # ... rounded up to the next half percent


def round_up_bound(measured_max: np.ndarray) -> np.ndarray:
    """The stated bound for a measured max |eps| (relative): next half percent at least
    0.4 points above, e.g. 7.31 % -> 8.0 %, 4.27 % -> 5.0 %.  NaN stays NaN."""
    m = np.asarray(measured_max, dtype=float)
    # the small offset keeps an exact multiple (up to binary rounding) from rising a step
    return np.ceil((m + MARGIN_ABOVE_MAX) / ROUND_TO - 1e-9) * ROUND_TO


@dataclass(frozen=True)
class FrequencyErrorBound:
    """L_j(t_k) per flight-time point t_k (s), with the measured max it was rounded from.

    ``bound`` and ``measured_max`` are (n_points, 3) relative errors; ``seeds`` and
    ``runs`` say how much was measured."""

    times: tuple[float, ...]
    bound: np.ndarray
    measured_max: np.ndarray
    seeds: int = 0
    runs: int = 0

    def __post_init__(self) -> None:
        b = np.asarray(self.bound, dtype=float)
        if b.shape != (len(self.times), 3):
            raise ValueError(f"bound must be ({len(self.times)}, 3), got {b.shape}")
        if np.any(np.diff(self.times) <= 0.0):
            raise ValueError("times must be strictly increasing")

    @property
    def pooled(self) -> np.ndarray:
        """The max over the table per mode (used outside it and where a point has NaN)."""
        return np.nanmax(np.asarray(self.bound, dtype=float), axis=0)

    def at(self, t: float) -> tuple[float, float, float]:
        """L (relative, per mode) at flight time ``t`` (s)."""
        times = np.asarray(self.times)
        b = np.asarray(self.bound, dtype=float)
        if t < times[0] or t > times[-1]:
            row = self.pooled
        else:
            k = int(np.searchsorted(times, t))
            row = b[k] if times[k] == t else np.fmax(b[k - 1], b[k])
            row = np.where(np.isfinite(row), row, self.pooled)
        return (float(row[0]), float(row[1]), float(row[2]))

    def to_yaml(self, *, header: str = "") -> str:
        """The YAML text ``load_bound`` reads (``header``: comment lines, provenance)."""
        lines = [f"# {h}" if h else "#" for h in header.splitlines()]
        lines += [f"seeds: {self.seeds}", f"runs: {self.runs}", "points:"]

        def fmt(row: np.ndarray) -> str:
            return "[" + ", ".join("null" if not np.isfinite(x) else f"{x:.5f}"
                                   for x in row) + "]"

        for t, b, m in zip(self.times, np.asarray(self.bound), np.asarray(self.measured_max),
                           strict=True):
            lines.append(f"  - {{t_s: {t:g}, bound_rel: {fmt(b)}, measured_max_rel: {fmt(m)}}}")
        return "\n".join(lines) + "\n"


def default_bound_path() -> Path:
    return packaged_data("freq_error_bound.yaml")


def _rel_list(r: Reader, name: str) -> np.ndarray:
    raw = r.raw(name)
    if not isinstance(raw, list) or len(raw) != 3:
        raise r.error(name, "must be a list of 3 relative errors (null for not measured)")
    out = []
    for x in raw:
        if x is None:
            out.append(np.nan)
        elif isinstance(x, (int, float)) and not isinstance(x, bool) and 0.0 <= x < 1.0:
            out.append(float(x))
        else:
            raise r.error(name, f"entries must be numbers in [0, 1) or null, got {x!r}")
    return np.array(out)


def load_bound(path: str | Path | None = None) -> FrequencyErrorBound:
    """Read a bound table (default: the packaged one, measured on the packaged vehicle)."""
    data, source = load_yaml_mapping(default_bound_path() if path is None else path)
    top = Reader(data, source=source)
    points = top.children("points")
    if not points:
        raise top.error("points", "needs at least one flight-time point")
    times = [p.number("t_s", minimum=0.0) for p in points]
    if np.any(np.diff(times) <= 0.0):
        raise top.error("points", "t_s must be strictly increasing")
    bound = np.array([_rel_list(p, "bound_rel") for p in points])
    measured = np.array([_rel_list(p, "measured_max_rel") for p in points])
    if np.all(np.isnan(bound), axis=0).any():
        raise top.error("points", "every mode needs a bound at one point at least")
    return FrequencyErrorBound(times=tuple(times), bound=bound, measured_max=measured,
                               seeds=top.integer("seeds", 0, minimum=0),
                               runs=top.integer("runs", 0, minimum=0))
