r"""The perturbed frozen loop of one design at one flight time, evaluated in batches.

At box coordinates u (:mod:`flv_ros.core.robustness.box`) the plant is
:func:`flv_ros.core.linear_loop.plant_ss` of the perturbed model and servo, the controller
:func:`flv_ros.core.linear_loop.controller_ss` of the design on the nominal model at
omega_hat(u); the closed loop is :func:`flv_ros.core.linear_loop.closed_loop`.

* Modal damping of mode j: the closed-loop eigenvalues z_i, s_i = ln(z_i)/dt; among the
  poles with |s_i| within +-15 % of the perturbed omega_j (the structural pole and any
  filter or controller pole it couples with) the smallest zeta_i = -Re s_i / |s_i| (the
  nearest pole if none is inside).  The eigenvalues of all the loops of a batch that share
  one state dimension come from one stacked ``numpy.linalg.eigvals`` call.
* Rigid-loop margins: L(z) = -K(z) P_rigid(z) on a logarithmic grid up to 0.99 Nyquist,
  the plant and the controller responses from stacked solves of (zI - A) x = B (each
  cached, the rigid plant depends on M_alpha, Z_alpha, servo and delay only; the plant's
  delay register summed in closed form, :func:`plant_freqresp`); crossings
  bracketed on the grid and refined with ``scipy.optimize.brentq`` on the exact response,
  with the rules of :func:`flv_ros.core.analysis.margins` (PM of the smallest magnitude,
  GM closest to 0 dB, delay margin PM/w_gc).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.optimize import brentq

from flv_ros.core.analysis import Margins
from flv_ros.core.analysis.margins import grid_top
from flv_ros.core.linear_loop import (
    StateSpace,
    closed_loop,
    controller_ss,
    frozen_loop,
    plant_ss,
)
from flv_ros.core.plant import NX
from flv_ros.core.robustness.box import PARAMS, RIGID_PARAMS, UncertaintyBox
from flv_ros.core.scenario import DEFAULT_RATE_HZ
from flv_ros.core.vehicle import Vehicle

MODE_BAND = 0.15  # relative half-width of the annulus around each omega_j
N_GRID = 1500  # frequency points of the margins grid


def freqresp_batch(ss: StateSpace, w: np.ndarray) -> np.ndarray:
    """Response at z = e^{j w dt}, shape (n_w, n_out, n_in), one stacked solve."""
    z = np.exp(1j * np.asarray(w, dtype=float) * ss.dt)
    n = ss.n_states
    if n == 0:
        return np.broadcast_to(ss.D, (z.size, *ss.D.shape)).astype(complex)
    M = z[:, None, None] * np.eye(n)[None] - ss.A[None]
    x = np.linalg.solve(M, np.broadcast_to(ss.B, (z.size, *ss.B.shape)).astype(complex))
    return ss.C[None] @ x + ss.D[None]


def plant_freqresp(plant: StateSpace, w: np.ndarray) -> np.ndarray:
    """Response of a :func:`~flv_ros.core.linear_loop.plant_ss` plant, (n_w, 2, 1).

    The delay register is summed in closed form: state NX + i - 1 holds u[k - i] and
    enters the plane's states through column A[:NX, NX + i - 1], so
    P(z) = C_x (zI - Phi)^{-1} (B_x + sum_i A[:NX, NX + i - 1] z^{-i}) with Phi the
    plane block: an 11-state solve per frequency instead of one of the full register."""
    z = np.exp(1j * np.asarray(w, dtype=float) * plant.dt)
    lags = plant.A[:NX, NX:]  # (NX, nd)
    zi = z[:, None] ** -np.arange(1, lags.shape[1] + 1)[None, :]  # (n_w, nd)
    rhs = plant.B[:NX, 0][None, :] + zi @ lags.T  # (n_w, NX)
    M = z[:, None, None] * np.eye(NX)[None] - plant.A[None, :NX, :NX]
    x = np.linalg.solve(M, rhs[:, :, None].astype(complex))
    return plant.C[None, :, :NX] @ x


def damping_from_eigs(lam: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
    """Per mode the smallest damping of the poles near omega_j (module docstring), (3,)."""
    lam = lam[np.abs(lam) > 1e-12].astype(complex)
    s = np.log(lam) / dt
    mag = np.abs(s)
    zeta = -s.real / np.maximum(mag, 1e-300)
    out = np.empty(len(omega))
    for j, w in enumerate(omega):
        near = np.abs(mag - w) <= MODE_BAND * w
        near &= s.imag >= 0
        out[j] = zeta[near].min() if near.any() else zeta[np.argmin(np.abs(s - 1j * w))]
    return out


def margins_from_grid(w: np.ndarray, h: np.ndarray, at) -> Margins:
    """Margins from the grid response ``h`` and the exact scalar response ``at(w)``."""
    mag = np.abs(h) - 1.0
    pms, wgcs, gms, wpcs = [], [], [], []
    for i in np.flatnonzero(np.sign(mag[:-1]) != np.sign(mag[1:])):
        wc = brentq(lambda x: abs(at(x)) - 1.0, w[i], w[i + 1], xtol=1e-10)
        pm = np.degrees(np.angle(at(wc))) + 180.0
        pms.append((pm + 180.0) % 360.0 - 180.0)
        wgcs.append(wc)
    for i in np.flatnonzero(np.sign(h.imag[:-1]) != np.sign(h.imag[1:])):
        if h.real[i] >= 0 and h.real[i + 1] >= 0:
            continue
        wp = brentq(lambda x: at(x).imag, w[i], w[i + 1], xtol=1e-10)
        val = at(wp)
        if val.real < 0:
            gms.append(-20.0 * np.log10(abs(val)))
            wpcs.append(wp)
    pm, wgc, gm, wpc = float("inf"), float("nan"), float("inf"), float("nan")
    if pms:
        k = int(np.argmin(np.abs(pms)))
        pm, wgc = float(pms[k]), float(wgcs[k])
    if gms:
        k = int(np.argmin(np.abs(gms)))
        gm, wpc = float(gms[k]), float(wpcs[k])
    dm = float(np.radians(pm) / wgc) if pms else float("inf")
    return Margins(gm, pm, dm, wgc, wpc)


class LoopEvaluator:
    """Perturbed loops of ``design`` at flight time ``t`` over ``box`` (module docstring)."""

    def __init__(self, vehicle: Vehicle, t: float, design: str, box: UncertaintyBox, *,
                 plane: str = "pitch", rate_hz: float = DEFAULT_RATE_HZ):
        self.nominal = fl = frozen_loop(vehicle, t, design, plane=plane, rate_hz=rate_hz)
        self.t, self.design, self.box, self.dt = float(t), design, box, fl.dt
        self._ctrl: dict[tuple, StateSpace] = {}
        self._ctrl_fr: dict[tuple, np.ndarray] = {}
        self._plant_fr: dict[tuple, tuple[StateSpace, np.ndarray]] = {}
        self.w = np.logspace(-2.0, np.log10(grid_top(fl.dt)), N_GRID)
        w0 = np.asarray(fl.model.omega, dtype=float)
        k0, k1 = self.controller(w0), self.controller(1.05 * w0)
        self.uses_estimates = not all(
            a.shape == b.shape and np.allclose(a, b, rtol=0, atol=1e-14)
            for a, b in ((k0.A, k1.A), (k0.B, k1.B), (k0.C, k1.C), (k0.D, k1.D)))

    @property
    def active(self) -> list[bool]:
        """Coordinates that change this design's loop (eps only if it uses estimates)."""
        return [p != "eps" or (self.uses_estimates and any(self.box.eps_bound))
                for p in PARAMS]

    def controller(self, omega_hat: np.ndarray) -> StateSpace:
        key = tuple(np.round(np.asarray(omega_hat, dtype=float), 12))
        if key not in self._ctrl:
            fl = self.nominal
            # classical / robust: the synthesised controller of the nominal loop (designed on
            # the nominal plant, it does not depend on omega_hat)
            self._ctrl[key] = controller_ss(self.design, fl.model, fl.servo, fl.gains, fl.dt,
                                            omega_hat=np.asarray(omega_hat, dtype=float),
                                            omega_c=fl.omega_c, fixed=fl.ctrl)
        return self._ctrl[key]

    def closed_parts(self, u: Sequence[float]) -> tuple[StateSpace, StateSpace]:
        """(perturbed plant, controller at omega_hat) at ``u``."""
        pm, ps, w_hat = self.box.perturb(self.nominal.model, self.nominal.servo, u)
        return plant_ss(pm, ps, self.dt), self.controller(w_hat)

    def closed(self, u: Sequence[float]) -> tuple[StateSpace, np.ndarray]:
        """The perturbed closed loop at ``u`` and the perturbed modal frequencies."""
        pm, _, _ = self.box.perturb(self.nominal.model, self.nominal.servo, u)
        return closed_loop(*self.closed_parts(u)), pm.omega

    def damping(self, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Worst modal damping per mode (n, 3) and spectral radius (n,) at the rows of U."""
        U = np.atleast_2d(np.asarray(U, dtype=float))
        mats, omegas = [], []
        for u in U:
            cl, om = self.closed(u)
            mats.append(cl.A)
            omegas.append(om)
        zeta = np.empty((U.shape[0], 3))
        rho = np.empty(U.shape[0])
        by_n: dict[int, list[int]] = {}
        for i, a in enumerate(mats):
            by_n.setdefault(a.shape[0], []).append(i)
        for idx in by_n.values():
            lam = np.linalg.eigvals(np.stack([mats[i] for i in idx]))
            for r, i in enumerate(idx):
                zeta[i] = damping_from_eigs(lam[r], omegas[i], self.dt)
                rho[i] = float(np.max(np.abs(lam[r])))
        return zeta, rho

    def margins(self, u: Sequence[float]) -> Margins:
        """Rigid-loop margins at ``u`` (module docstring)."""
        u = np.asarray(u, dtype=float)
        pm, ps, w_hat = self.box.perturb(self.nominal.model, self.nominal.servo, u)
        rk = tuple(np.round(u[[PARAMS.index(p) for p in RIGID_PARAMS if p not in
                                ("omega", "eps")]], 12))
        if rk not in self._plant_fr:
            p = plant_ss(pm, ps, self.dt, rigid=True)
            self._plant_fr[rk] = (p, plant_freqresp(p, self.w))
        plant, p_fr = self._plant_fr[rk]
        k = self.controller(w_hat)
        ck = tuple(np.round(w_hat, 12))
        if ck not in self._ctrl_fr:
            self._ctrl_fr[ck] = freqresp_batch(k, self.w)
        h = -(self._ctrl_fr[ck] @ p_fr)[:, 0, 0]

        def at(x: float) -> complex:
            ww = np.array([x])
            return complex(-(freqresp_batch(k, ww) @ plant_freqresp(plant, ww))[0, 0, 0])

        return margins_from_grid(self.w, h, at)
