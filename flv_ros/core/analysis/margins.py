r"""Classical margins of a loop broken at the actuator input; flex-mode margins; damping.

Rigid margins (DESIGN §5).  The loop is broken at the actuator input, L(z) = -K(z) P(z)
(:mod:`flv_ros.core.linear_loop`, discrete and exact at the graph rate; with the rigid
plant, bending removed, these are the margins of the rigid loop with the vibration
control's filters in it).  On a dense logarithmic grid up to 0.99 Nyquist the crossings
are bracketed and refined with ``scipy.optimize.brentq`` on the exact response:

* gain crossovers |L(j w_gc)| = 1, phase margin PM = 180 deg + arg L(j w_gc) (wrapped to
  (-180, 180]); the reported PM is the one of smallest magnitude (python-control's rule),
  ``crossover_rad_s`` its w_gc;
* phase crossovers arg L(j w_pc) = -180 deg, GM_i = -20 log10 |L(j w_pc,i)| dB.  The
  reported ``gain_margin_db`` is the one closest to 0 dB (python-control's rule; negative:
  a gain-reduction margin of the unstable-aero vehicle).  Both sides: the low-side
  (gain-reduction) margin is min over crossings with |L| > 1 of 20 log10 |L| (how far the
  gain may drop), the high-side margin min over crossings with |L| < 1 of -20 log10 |L|
  (both positive numbers; inf: no such crossing);
* delay margin = PM [rad] / w_gc [rad/s] (s).
PM cost of a mode = PM(none) - PM(mode) on the same rigid plant.

Flex-mode margins (NASA SP-8036 practice).  On the flexible loop, per bending mode j, the
band B_j: from 0.6 w_1 (mode 1) or sqrt(w_{j-1} w_j) to sqrt(w_j w_{j+1}) (mode 3: to 0.99
Nyquist).  If max_{B_j} |L| < 1 the mode is gain-stabilised, margin = -20 log10 max |L| dB
(the attenuation); otherwise phase-stabilised, margin = min over the unit-gain crossings
in B_j of |wrap(arg L + 180 deg)| (the phase distance to -180 deg, either side).

Modal damping: the closed-loop (flexible) eigenvalue z nearest each mode, s = ln(z)/dt,
zeta = -Re s / |s|.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import brentq

from flv_ros.core.linear_loop import FrozenLoop, StateSpace

FLEX_LOW = 0.6  # the lower edge of mode 1's band, x omega_1
NYQUIST_FRACTION = 0.99  # the frequency grids end just below Nyquist (z = -1 excluded)


def grid_top(dt: float) -> float:
    """The top of the frequency grids of a loop sampled at ``dt``: 0.99 pi / dt, rad/s."""
    return NYQUIST_FRACTION * np.pi / dt


@dataclass(frozen=True)
class Margins:
    """Classical margins of a loop broken at the actuator input."""

    gain_margin_db: float
    phase_margin_deg: float
    delay_margin_s: float
    crossover_rad_s: float
    phase_crossover_rad_s: float
    gain_margin_low_db: float = float("inf")
    gain_margin_high_db: float = float("inf")


def _siso(loop: StateSpace, w: float) -> complex:
    return complex(loop.freqresp(np.array([w]))[0, 0, 0])


def _gain_crossings(loop: StateSpace, w: np.ndarray, h: np.ndarray) -> list[float]:
    mag = np.abs(h) - 1.0
    return [brentq(lambda x: abs(_siso(loop, x)) - 1.0, w[i], w[i + 1], xtol=1e-12)
            for i in np.flatnonzero(np.sign(mag[:-1]) != np.sign(mag[1:]))]


def _wrap180(deg: float) -> float:
    return (deg + 180.0) % 360.0 - 180.0


def margins(loop: StateSpace, *, n_grid: int = 6000, w_min: float = 0.01) -> Margins:
    """Gain (closest to 0 dB, low side, high side), phase and delay margins of ``loop``."""
    w_max = grid_top(loop.dt)
    w = np.logspace(np.log10(w_min), np.log10(w_max), n_grid)
    h = loop.freqresp(w)[:, 0, 0]
    wgcs = _gain_crossings(loop, w, h)
    pms = [_wrap180(np.degrees(np.angle(_siso(loop, wc))) + 180.0) for wc in wgcs]
    gms, wpcs = [], []
    # phase crossings of -180 deg (mod 360): zeros of Im L with Re L < 0
    for i in np.flatnonzero(np.sign(h.imag[:-1]) != np.sign(h.imag[1:])):
        if h.real[i] >= 0 and h.real[i + 1] >= 0:
            continue
        wp = brentq(lambda x: _siso(loop, x).imag, w[i], w[i + 1], xtol=1e-12)
        val = _siso(loop, wp)
        if val.real < 0:
            gms.append(-20.0 * np.log10(abs(val)))
            wpcs.append(wp)
    if pms:
        k = int(np.argmin(np.abs(pms)))
        pm, wgc = float(pms[k]), float(wgcs[k])
    else:
        pm, wgc = float("inf"), float("nan")
    if gms:
        k = int(np.argmin(np.abs(gms)))
        gm, wpc = float(gms[k]), float(wpcs[k])
    else:
        gm, wpc = float("inf"), float("nan")
    low = min((-g for g in gms if g < 0.0), default=float("inf"))
    high = min((g for g in gms if g >= 0.0), default=float("inf"))
    return Margins(gm, pm, float(np.radians(pm) / wgc) if pms else float("inf"), wgc, wpc,
                   float(low), float(high))


def flex_bands(omega: np.ndarray, dt: float) -> list[tuple[float, float]]:
    """The band B_j of each mode (module docstring)."""
    w = np.asarray(omega, dtype=float)
    edges = [FLEX_LOW * w[0]] + [float(np.sqrt(a * b)) for a, b in zip(w[:-1], w[1:],
                                                                          strict=True)]
    edges.append(grid_top(dt))
    return [(edges[j], edges[j + 1]) for j in range(w.size)]


def flex_margins(loop: StateSpace, omega: np.ndarray, *, n_grid: int = 1500
                 ) -> list[dict[str, Any]]:
    """Per mode ``{"type": "gain"|"phase", "value": dB|deg}`` of the flexible ``loop``."""
    out = []
    for lo, hi in flex_bands(omega, loop.dt):
        w = np.logspace(np.log10(lo), np.log10(hi), n_grid)
        h = loop.freqresp(w)[:, 0, 0]
        peak = float(np.max(np.abs(h)))
        if peak < 1.0:
            out.append({"type": "gain", "value": float(-20.0 * np.log10(peak))})
            continue
        cross = _gain_crossings(loop, w, h)
        dist = [abs(_wrap180(np.degrees(np.angle(_siso(loop, wc))) + 180.0)) for wc in cross]
        out.append({"type": "phase", "value": float(min(dist)) if dist else 0.0})
    return out


def spectral_radius(A: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0


def modal_damping(fl: FrozenLoop) -> np.ndarray:
    """Closed-loop damping ratio of the eigenvalue nearest each mode (flexible loop)."""
    lam = np.linalg.eigvals(fl.closed().A).astype(complex)
    lam = lam[np.abs(lam) > 1e-12]
    s = np.log(lam) / fl.dt
    out = []
    for w in fl.model.omega:
        i = int(np.argmin(np.abs(s - 1j * w)))
        out.append(float(-s[i].real / abs(s[i])))
    return np.array(out)
