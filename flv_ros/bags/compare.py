"""Compare two runs topic by topic and metric by metric; name what moved and by how much.

Used by the golden-bag regression test, ``flv-ros replay --rerun`` and the replay tests.
Series are compared per topic field (``/flv/ins/rate y`` = pitch rate...) over the
common ticks; metrics are the summary's keys (lists element by element).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from flv_ros.core.closed_loop import SimResult

# SimResult field -> (topic, how the field is named there)
SERIES = {
    "ins_rate": ("/flv/ins/rate", ("y (pitch)", "z (yaw)")),
    "ins_angle": ("/flv/ins/angle", ("y (pitch)", "z (yaw)")),
    "command": ("/flv/controller/command", ("y (pitch)", "z (yaw)")),
    "delta": ("/flv/plant/truth", ("pitch.delta", "yaw.delta")),
    "rigid": ("/flv/plant/truth", ("alpha", "q", "theta")),
    "g": ("/flv/plant/truth", ("g1", "g2", "g3")),
    "g_dot": ("/flv/plant/truth", ("g1_dot", "g2_dot", "g3_dot")),
    "truth_omega": ("/flv/plant/truth", ("omega1", "omega2", "omega3")),
    "omega_hat": ("/flv/estimator/modes", ("omega_hat1", "omega_hat2", "omega_hat3")),
    "omega_used": ("/flv/controller/frequency_in_use",
                   ("omega_used1", "omega_used2", "omega_used3")),
}
# series bags recorded before their topic existed lack: missing in the first (recorded)
# run only, they are not a behaviour change
ADDED_SERIES = ("omega_used",)


@dataclass
class Difference:
    """One series or metric that differs."""

    what: str  # "topic field" or "metric key"
    max_abs: float
    max_rel: float
    first_tick: int | None = None

    def __str__(self) -> str:
        where = f" (first at tick {self.first_tick})" if self.first_tick is not None else ""
        return f"{self.what}: max |diff| {self.max_abs:.3e}, relative {self.max_rel:.3e}{where}"


def _label(field: str, idx: tuple[int, ...]) -> str:
    topic, names = SERIES[field]
    if field in ("ins_rate", "ins_angle", "command", "delta"):
        return f"{topic} {names[idx[0]]}"
    plane = ("pitch", "yaw")[idx[0]]
    return f"{topic} {plane}.{names[idx[1]]}"


def compare_series(a: SimResult, b: SimResult, *, rtol: float = 0.0, atol: float = 0.0
                   ) -> list[Difference]:
    """Differences between two results' series (``|a-b| > atol + rtol |a|``)."""
    out: list[Difference] = []
    if len(a.t) != len(b.t):
        out.append(Difference(f"tick count {len(a.t)} vs {len(b.t)}",
                              abs(len(a.t) - len(b.t)), 1.0))
    n = min(len(a.t), len(b.t))
    for name in SERIES:
        x, y = getattr(a, name), getattr(b, name)
        if x is None or y is None:
            if x is None and name in ADDED_SERIES:
                continue
            if (x is None) != (y is None):
                out.append(Difference(f"{SERIES[name][0]} present in one run only", np.nan,
                                      np.nan))
            continue
        x, y = np.asarray(x[:n], float), np.asarray(y[:n], float)
        for idx in np.ndindex(*x.shape[1:]):
            xs, ys = x[(slice(None), *idx)], y[(slice(None), *idx)]
            d = np.abs(xs - ys)
            bad = ~(d <= atol + rtol * np.abs(xs)) & ~(np.isnan(xs) & np.isnan(ys))
            if bad.any():
                scale = max(float(np.nanmax(np.abs(xs))), 1e-300)
                out.append(Difference(_label(name, idx), float(np.nanmax(d)),
                                      float(np.nanmax(d)) / scale, int(np.argmax(bad))))
    return out


def _flat(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flat(v, key + "."))
        elif isinstance(v, list | tuple):
            for i, x in enumerate(v):
                out[f"{key}[{i}]"] = x
        else:
            out[key] = v
    return out


def compare_metrics(a: Mapping[str, Any], b: Mapping[str, Any], *, rtol: float = 0.0
                    ) -> list[Difference]:
    """Differences between two summaries (missing keys included)."""
    fa, fb = _flat(a), _flat(b)
    out = []
    for k in sorted(set(fa) | set(fb)):
        if k not in fa or k not in fb:
            out.append(Difference(f"metric {k} only in {'new' if k in fb else 'golden'}",
                                  np.nan, np.nan))
            continue
        x, y = fa[k], fb[k]
        if isinstance(x, int | float) and isinstance(y, int | float) and not isinstance(x, bool):
            d = abs(float(x) - float(y))
            if not d <= rtol * abs(float(x)):
                out.append(Difference(f"metric {k} ({x!r} -> {y!r})", d,
                                      d / max(abs(float(x)), 1e-300)))
        elif x != y:
            out.append(Difference(f"metric {k} ({x!r} -> {y!r})", np.nan, np.nan))
    return out


def report(diffs: list[Difference], *, limit: int = 20) -> str:
    """Human-readable list of the differences (largest relative first)."""
    if not diffs:
        return "no difference"
    order = sorted(diffs, key=lambda d: -(d.max_rel if np.isfinite(d.max_rel) else np.inf))
    lines = [str(d) for d in order[:limit]]
    if len(diffs) > limit:
        lines.append(f"... and {len(diffs) - limit} more")
    return "\n".join(lines)
