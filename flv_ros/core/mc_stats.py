r"""Failure statistics of a Monte Carlo campaign: Clopper-Pearson intervals, runs needed.

A design fails a run when the run is not *stable* (:mod:`flv_ros.core.montecarlo`).  With
k failures in n independent runs, the exact (Clopper-Pearson) two-sided interval of level
1 - alpha for the failure probability p is::

    lower = B^-1(alpha / 2; k, n - k + 1)        (0 when k = 0)
    upper = B^-1(1 - alpha / 2; k + 1, n - k)    (1 when k = n)

with B^-1(q; a, b) the q-quantile of the Beta(a, b) distribution.

*Runs needed* for a bound p_max (``--target-failure``): the smallest N whose upper limit
falls to p_max if the failures keep coming at the observed fraction f = k / n, i.e. the
smallest N with ``B^-1(1 - alpha / 2; f N + 1, N - f N) <= p_max`` (the Beta quantile
with real parameters; decreasing in N).  With no failure this is the closed form
``N = ceil(ln(alpha / 2) / ln(1 - p_max))`` (upper = 1 - (alpha / 2)^(1 / N)): 3688
runs for p_max = 0.001 at 95 %.  When f >= p_max no N reaches the bound (``None``).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

LEVEL = 0.95
N_MAX = 10**12  # runs: beyond this the bound is reported as out of reach


def clopper_pearson(k: int, n: int, level: float = LEVEL) -> tuple[float, float]:
    """(lower, upper) of the exact two-sided interval of k failures in n runs."""
    if n < 1 or not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n, n >= 1 (k={k}, n={n})")
    a = 1.0 - level
    lo = 0.0 if k == 0 else float(stats.beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi


def _upper_at(frac: float, n: float, level: float) -> float:
    k = frac * n
    if k >= n:
        return 1.0
    return float(stats.beta.ppf(1 - (1.0 - level) / 2, k + 1, n - k))


def runs_needed(k: int, n: int, target: float, level: float = LEVEL) -> int | None:
    """Smallest N whose upper limit reaches ``target`` at the observed fraction k / n
    (module docstring); None when k / n >= target (never reached)."""
    if not 0.0 < target < 1.0:
        raise ValueError(f"target must lie in (0, 1), got {target}")
    frac = k / n
    if frac >= target:
        return None
    if k == 0:
        return int(math.ceil(math.log((1.0 - level) / 2) / math.log1p(-target)))
    lo, hi = 1, 2
    while _upper_at(frac, hi, level) > target:
        lo, hi = hi, hi * 2
        if hi > N_MAX:
            return None
    while hi - lo > 1:  # bisection: upper(lo) > target >= upper(hi)
        mid = (lo + hi) // 2
        if _upper_at(frac, mid, level) > target:
            lo = mid
        else:
            hi = mid
    return hi


def failure_record(stable: np.ndarray, target: float | None = None,
                   level: float = LEVEL) -> dict:
    """Failures of one design over the runs (``stable`` (n,) bool): count, fraction, the
    interval and, with ``target``, the runs it would need (JSON-able)."""
    n = int(stable.size)
    k = int(np.sum(~np.asarray(stable, dtype=bool)))
    lo, hi = clopper_pearson(k, n, level)
    rec = {"n": n, "failures": k, "failure_fraction": k / n, "level": level,
           "interval": [lo, hi]}
    if target is not None:
        rec["target"] = target
        rec["target_met"] = hi <= target
        rec["runs_needed"] = runs_needed(k, n, target, level)
    return rec


def fmt_failures(summary: dict) -> str:
    """Markdown table of the failure fraction of each design with its interval and, if a
    target was given, the runs that interval would need (``summarize_campaign`` output)."""
    lines = ["| design | failures | failure fraction | 95 % interval (Clopper-Pearson) | "
             "runs needed for the target |", "|---|---|---|---|---|"]
    for name, rec in summary["modes"].items():
        f = rec["failure"]
        need = "–"
        if "target" in f:
            n = f["runs_needed"]
            need = (f"{n} (p ≤ {f['target']:g})" if n is not None
                    else f"never (observed ≥ {f['target']:g})")
        lo, hi = f["interval"]
        lines.append(f"| {name} | {f['failures']} / {f['n']} | {100 * f['failure_fraction']:.2f} % "
                     f"| [{100 * lo:.3f} %, {100 * hi:.3f} %] | {need} |")
    return "\n".join(lines)
