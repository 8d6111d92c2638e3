r"""Worst case of one design at one flight time over the uncertainty box.

Metrics (:mod:`flv_ros.core.robustness.evaluate`): the closed-loop damping of each mode
(smallest, per mode and overall), the spectral radius (largest), and the rigid-loop gain
margin (smallest |GM| in dB), phase margin (smallest, deg) and delay margin (smallest, s).

Search, in the normalised coordinates u in [-1, 1]^9 (only the coordinates that change
the design's loop, ``LoopEvaluator.active``):

1. every corner of the box (2^9 = 512 for a design that uses frequency estimates, 256
   otherwise; the margins on the 2^k corners of the rigid coordinates only, the others
   do not enter the rigid loop);
2. unless ``quick``: from the ``starts`` worst corners of each metric, a coordinate
   sweep (each live coordinate in turn over a line grid of 9 points, two passes; 5 points,
   one pass for the margins) that escapes the phase-like local minima of the delay and
   frequency coordinates, then a bounded local minimisation (``scipy.optimize.minimize``,
   method Powell, ``maxfev`` evaluations); the result is the worst of the corners and the
   local optima.

The worst case found is a lower bound on the true worst case (a search, not a proof);
the μ bound of :mod:`flv_ros.core.robustness.mu` is the check from the other side.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from flv_ros.core.robustness.box import PARAMS, RIGID_PARAMS, corners
from flv_ros.core.robustness.evaluate import LoopEvaluator

MARGIN_KEYS = ("gain_margin_db", "phase_margin_deg", "delay_margin_s")


def _margin_value(m, key: str) -> float:
    v = getattr(m, key)
    return abs(v) if key == "gain_margin_db" else v


def nominal_point(ev: LoopEvaluator) -> np.ndarray:
    """Box coordinates of the nominal loop: every parameter at nominal, no extra delay."""
    u = np.zeros(len(PARAMS))
    u[PARAMS.index("delay")] = -1.0
    return u


class _Tracker:
    """Keeps the worst (smallest) value of one metric and its coordinates."""

    def __init__(self) -> None:
        self.value, self.u = np.inf, None

    def offer(self, value: float, u: np.ndarray) -> None:
        if np.isfinite(value) and value < self.value or self.u is None:
            self.value, self.u = float(value), np.array(u, dtype=float)


def worst_case(ev: LoopEvaluator, *, quick: bool = False, starts: int = 2,
               maxfev: int = 120) -> dict:
    """Worst case of every metric (module docstring); a JSON-ready record."""
    active = np.array(ev.active)
    C = corners(active)
    zeta, rho = ev.damping(C)
    n_eval = C.shape[0]
    trackers = {f"modal_damping_{j + 1}": _Tracker() for j in range(3)}
    trackers["modal_damping_min"] = _Tracker()
    trackers["neg_spectral_radius"] = _Tracker()
    for i, u in enumerate(C):
        for j in range(3):
            trackers[f"modal_damping_{j + 1}"].offer(zeta[i, j], u)
        trackers["modal_damping_min"].offer(zeta[i].min(), u)
        trackers["neg_spectral_radius"].offer(-rho[i], u)
    rigid_active = active & np.isin(PARAMS, RIGID_PARAMS)
    Cr = corners(rigid_active)
    Cr[:, PARAMS.index("delay")] = np.where(rigid_active[PARAMS.index("delay")],
                                            Cr[:, PARAMS.index("delay")], -1.0)
    margs = [ev.margins(u) for u in Cr]
    n_margin = len(margs)
    for key in MARGIN_KEYS:
        trackers[key] = _Tracker()
        for u, m in zip(Cr, margs, strict=True):
            trackers[key].offer(_margin_value(m, key), u)
    if not quick:
        idx = np.flatnonzero(active)
        ridx = np.flatnonzero(rigid_active)

        def local(batch, x_starts: np.ndarray, dims: np.ndarray, tracker: _Tracker,
                  n_line: int, passes: int) -> int:
            count = 0
            for u0 in x_starts:
                u0 = u0.copy()
                line = np.linspace(-1.0, 1.0, n_line)
                for _ in range(passes):  # coordinate sweep: escapes the phase-like local minima
                    for i in dims:
                        U = np.repeat(u0[None], n_line, axis=0)
                        U[:, i] = line
                        vals = np.asarray(batch(U), dtype=float)
                        count += n_line
                        k = int(np.argmin(np.where(np.isfinite(vals), vals, np.inf)))
                        u0[i] = line[k]

                def f(x, u0=u0):
                    u = u0.copy()
                    u[dims] = x
                    return float(batch(u[None])[0])
                res = minimize(f, u0[dims], method="Powell", bounds=[(-1.0, 1.0)] * dims.size,
                               options={"maxfev": maxfev, "xtol": 1e-3, "ftol": 1e-6})
                u = u0.copy()
                u[dims] = np.clip(res.x, -1.0, 1.0)
                tracker.offer(f(u0[dims]), u0)  # Powell may end above its start
                tracker.offer(f(u[dims]), u)
                count += int(res.nfev) + 2
            return count

        def damp(U: np.ndarray, j: int) -> np.ndarray:  # every evaluated loop counts
            z, r = ev.damping(U)
            for u, zz, rr in zip(U, z, r, strict=True):
                trackers["neg_spectral_radius"].offer(-rr, u)
                trackers["modal_damping_min"].offer(zz.min(), u)
                for i in range(3):
                    trackers[f"modal_damping_{i + 1}"].offer(zz[i], u)
            return z[:, j]

        for j in range(3):
            order = np.argsort(zeta[:, j])[:starts]
            n_eval += local(lambda U, j=j: damp(U, j), C[order], idx,
                            trackers[f"modal_damping_{j + 1}"], 9, 2)
        for key in MARGIN_KEYS:
            vals = np.array([_margin_value(m, key) for m in margs])
            order = np.argsort(np.where(np.isfinite(vals), vals, np.inf))[:starts]
            n_margin += local(lambda U, key=key: [_margin_value(ev.margins(u), key) for u in U],
                              Cr[order], ridx, trackers[key], 5, 1)
    box = ev.box
    out = {}
    for key, tr in trackers.items():
        name = "spectral_radius" if key == "neg_spectral_radius" else key
        value = -tr.value if key == "neg_spectral_radius" else tr.value
        if key == "gain_margin_db" and tr.u is not None:
            value = ev.margins(tr.u).gain_margin_db  # the signed value at the worst |GM|
        out[name] = {"value": value, "u": tr.u.tolist(), "params": box.physical(tr.u)}
    sr_u = trackers["neg_spectral_radius"].u
    out["spectral_radius"]["value"] = float(ev.damping(sr_u)[1][0])
    out["evaluations"] = {"loops": int(n_eval), "margins": int(n_margin),
                          "corners": int(C.shape[0]), "local": not quick}
    return out
