r"""Stability margins of the rigid loop and the L1 small-gain check of the proposed control.

Margins (DESIGN §5).  The loop is broken at the actuator input, L(z) = -K(z) P_rigid(z)
(:mod:`flv_ros.core.linear_loop`, discrete and exact at the graph rate, bending removed so
the margins are those of the rigid loop with the vibration control's filters in it).  On
a dense logarithmic grid up to 0.99 Nyquist the crossings are bracketed and refined with
``scipy.optimize.brentq`` on the exact response:

* gain crossovers |L(j w_gc)| = 1, phase margin PM = 180 deg + arg L(j w_gc) (wrapped to
  (-180, 180]); the reported PM is the one of smallest magnitude (python-control's rule),
  ``crossover_rad_s`` its w_gc;
* phase crossovers arg L(j w_pc) = -180 deg, gain margin GM = -20 log10 |L(j w_pc)| dB;
  the reported GM is the one closest to 0 dB (python-control's rule; negative: a gain
  reduction margin of the unstable-aero vehicle);
* delay margin = PM [rad] / w_gc [rad/s] (s).
PM cost of a mode = PM(none) - PM(mode) on the same rigid plant.

L1 small gain (the loop and the uncertainty it closes).  The proposed component of mode
j, at estimate omega_hat_j = omega_j (1 + eps_j), is the LTI map T_j(eps_j) of
:mod:`flv_ros.core.vibration` (c_j, b_j and the demodulation all depend on omega_hat).
To first order, T_j(eps) = T_j(0) + eps M_j,  M_j = dT_j/d eps (state space of the
derivative: [[A, A'], [0, A]], with A' = dA/d eps etc. by central differences).  The loop
closed with the correct estimates is the nominal G_0 (stable, checked by eigenvalues); the
estimation error enters as the perturbation

    v_j = eps_j(t) z_j,   z_j = M_j q_T,   v = sum_j v_j added at the actuator input

so the loop the small-gain theorem closes is G: v -> z (3 x 3, z from the closed-loop
q_T through M_j) against Delta = diag(eps_j(t)), |eps_j(t)| <= L; Delta is Lipschitz
with constant L (the estimator's verified relative error bound, issue 3: 3 %).  Stable if
||G||_L1 L < 1, margin 1 - ||G||_L1 L.  For the sampled loop ||G||_L1 is the l1 norm of
the impulse response, max_i sum_j sum_k |g_ij[k]| (the induced infinity-norm gain; the
discrete counterpart of int |g(t)| dt).  The sum is truncated at K when the rigorous
tail bound, with A = V Lambda V^-1::

    sum_{k>=K} |g_ij[k]| <= sum_m |(C V)_im (V^-1 B)_mj| |lambda_m|^(K-1) / (1 - |lambda_m|)

is <= 1e-6 of the total.  The second-order remainder O(eps^2) is not covered by the
first-order bound; :func:`eigen_check_eps` checks the frozen loops at eps = +-L exactly.

Structured (per-mode) bound with diagonal scaling.  Delta = diag(eps_1, eps_2, eps_3)
is diagonal, so for any positive diagonal D the loop (G, Delta) is the loop
(D G D^-1, D Delta D^-1 = Delta): the small-gain condition ||D G D^-1||_l1 L < 1 is
sufficient for every D.  With N_ij = sum_k |g_ij[k]| (the entry-wise l1 norms),
||D G D^-1||_l1 <= max_i sum_j d_i N_ij / d_j, and the infimum over D of the right side
is the Perron root rho(N) (attained at d_j = 1/x_j, x the Perron vector of N: every row
sum equals rho(N)).  So the loop is stable for all |eps_j(t)| <= L if rho(N) L < 1; the
largest tolerable estimation error is eps* = 1/rho(N), the structured margin
1 - rho(N) L.  (Here the three perturbation outputs enter at the same actuator, so the
columns of N are equal, N = n 1^T, and rho(N) = sum_i n_i: the scaling replaces
3 max_i n_i by sum_i n_i.)

The bound L.  eps is the relative error of the frequency the *controller* demodulates at
(omega_used), not of the estimator's samples.  The estimator's tests (issue 3) assert
<= 3 % at 0 dB band SNR and <= 0.5 % at 20 dB open loop (:data:`FREQ_ERROR_BOUND`,
:data:`FREQ_ERROR_BOUND_20DB`, the ``--bound`` of ``analyze``), but in closed loop its
mode-1 estimate is biased 5-9 % (docs/vibration.md), so 3 % did not bound what the old
controller used.  The controller now holds the frequency with a frequency-locked loop on
its own demodulator (:mod:`flv_ros.core.vibration`); what it guarantees is not a proof but
a measured bound: the largest steady (after 10 s) |eps_used| per mode over the frozen-time
table and the default scenario was 6.5 / 4.1 / 2.1 %, rounded up to
L_cl = (7, 4.5, 2.5) % (:data:`FREQ_ERROR_BOUND_CL`; the acquisition transient after a first
lock, up to ~20 %, is outside it).  With per-mode bounds the structured condition is
rho(diag(L_cl) N) < 1 (= sum_j L_j n_j here), reported as ``l1_structured_margin_cl``; the
exact frozen loops at the corners omega_hat_j = omega_j (1 +- L_j) are checked by
eigenvalues (``eps_check_cl_spectral_radius``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from flv_ros.core.linear_loop import (
    LINEAR_MODES,
    FrozenLoop,
    StateSpace,
    closed_loop,
    frozen_loop,
    proposed_component_ss,
)
from flv_ros.core.vehicle import Vehicle
from flv_ros.core.vibration import DEFAULT_DESIGN, ProposedDesign

FREQ_ERROR_BOUND = 0.03  # L: the estimator's verified relative error bound at 0 dB (issue 3)
FREQ_ERROR_BOUND_20DB = 0.005  # the verified steady bound at 20 dB band SNR (issue 3)
# closed-loop steady bound of the controller's frequency per mode (measured, module docstring)
FREQ_ERROR_BOUND_CL = (0.07, 0.045, 0.025)
CL_CORNERS = ((1, 1, 1), (-1, -1, -1), (1, -1, 1), (-1, 1, -1))
L1_TAIL_REL = 1e-6


@dataclass(frozen=True)
class Margins:
    """Classical margins of a loop broken at the actuator input."""

    gain_margin_db: float
    phase_margin_deg: float
    delay_margin_s: float
    crossover_rad_s: float
    phase_crossover_rad_s: float


def _siso(loop: StateSpace, w: float) -> complex:
    return complex(loop.freqresp(np.array([w]))[0, 0, 0])


def margins(loop: StateSpace, *, n_grid: int = 6000, w_min: float = 0.01) -> Margins:
    """Gain, phase and delay margins of ``loop`` (module docstring)."""
    w_max = 0.99 * np.pi / loop.dt
    w = np.logspace(np.log10(w_min), np.log10(w_max), n_grid)
    h = loop.freqresp(w)[:, 0, 0]
    mag = np.abs(h) - 1.0
    phase = np.unwrap(np.angle(h))
    pms, wgcs = [], []
    for i in np.flatnonzero(np.sign(mag[:-1]) != np.sign(mag[1:])):
        wc = brentq(lambda x: abs(_siso(loop, x)) - 1.0, w[i], w[i + 1], xtol=1e-12)
        pm = np.degrees(np.angle(_siso(loop, wc))) + 180.0
        pm = (pm + 180.0) % 360.0 - 180.0
        pms.append(pm)
        wgcs.append(wc)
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
    del phase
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
    return Margins(gm, pm, float(np.radians(pm) / wgc) if pms else float("inf"), wgc, wpc)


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


def l1_norm(ss: StateSpace, *, tail_rel: float = L1_TAIL_REL, max_steps: int = 2_000_000
            ) -> tuple[float, np.ndarray, int, float]:
    """l1 norm of a stable discrete system's impulse response (module docstring).

    Returns (norm = max row sum, per-entry sums (n_out, n_in), steps K, tail bound).
    """
    A, B, C, D = ss.A, ss.B, ss.C, ss.D
    lam, V = np.linalg.eig(A)
    if np.max(np.abs(lam)) >= 1.0:
        raise ValueError("system is not stable (spectral radius >= 1)")
    CV = C @ V
    WB = np.linalg.solve(V, B)
    mag = np.abs(lam)
    coef = np.abs(CV)[:, :, None] * np.abs(WB)[None, :, :]  # (out, modes, in)
    sums = np.abs(D).astype(float)
    x = B.copy()  # x_k = A^(k-1) B, g_k = C x_k for k >= 1
    k = 1
    chunk = 2000
    while True:
        for _ in range(chunk):
            sums += np.abs(C @ x)
            x = A @ x
            k += 1
        tail = np.einsum("omi,m->oi", coef, mag ** (k - 1) / (1.0 - mag))
        rows = sums.sum(axis=1)
        if np.all(tail.sum(axis=1) <= tail_rel * np.maximum(rows, 1e-300)) or k > max_steps:
            break
    return float(rows.max()), sums, k - 1, float(tail.sum(axis=1).max())


def _derivative_ss(fl: FrozenLoop, j: int, design: ProposedDesign, h: float = 1e-6
                   ) -> StateSpace:
    """M_j = dT_j/d eps at eps = 0 (module docstring), input q_T."""
    w0 = np.array(fl.model.omega, dtype=float)

    def comp(eps: float) -> StateSpace:
        w = w0.copy()
        w[j] *= 1.0 + eps
        return proposed_component_ss(fl.model, fl.servo, fl.gains, w, fl.dt, design)

    s0, sp, sm = comp(0.0), comp(h), comp(-h)
    dA, dB = (sp.A - sm.A) / (2 * h), (sp.B - sm.B) / (2 * h)
    dC, dD = (sp.C - sm.C) / (2 * h), (sp.D - sm.D) / (2 * h)
    n = s0.n_states
    A = np.block([[s0.A, dA], [np.zeros((n, n)), s0.A]])
    B = np.vstack([dB, s0.B])
    C = np.hstack([s0.C, dC])
    return StateSpace(A, B, C, dD, fl.dt)


def l1_loop(fl: FrozenLoop, design: ProposedDesign = DEFAULT_DESIGN) -> StateSpace:
    """G: v (3, at the actuator input) -> z = (M_1 q_T, M_2 q_T, M_3 q_T)."""
    M = [_derivative_ss(fl, j, design) for j in range(3)]
    n = sum(m.n_states for m in M)
    A = np.zeros((n, n))
    B = np.zeros((n, 1))
    C = np.zeros((3, n))
    D = np.zeros((3, 1))
    i = 0
    for j, m in enumerate(M):
        k = m.n_states
        A[i:i + k, i:i + k] = m.A
        B[i:i + k] = m.B
        C[j, i:i + k] = m.C[0]
        D[j] = m.D[0]
        i += k
    stacked = StateSpace(A, B, C, D, fl.dt)
    return closed_loop(fl.plant, fl.ctrl, extra_out=stacked, n_inject=3)


def structured_l1(sums: np.ndarray) -> tuple[float, np.ndarray]:
    """(rho(N), d): the Perron root of the entry-wise l1 norms N and the scaling d = 1/x
    with which every row sum of D N D^-1 equals rho(N) (module docstring)."""
    N = np.asarray(sums, dtype=float)
    lam, vec = np.linalg.eig(N)
    i = int(np.argmax(lam.real))
    x = np.abs(vec[:, i].real)
    return float(lam[i].real), 1.0 / x


def eigen_check_eps(vehicle: Vehicle, t: float, eps, *, plane: str = "pitch",
                    rate_hz: float = 500.0, design: ProposedDesign = DEFAULT_DESIGN) -> float:
    """Spectral radius of the flexible proposed loop with omega_hat_j = omega_j (1 + eps_j)
    (``eps`` a number or one per mode)."""
    w = vehicle.at(t).plane(plane).omega * (1.0 + np.asarray(eps, dtype=float))
    fl = frozen_loop(vehicle, t, "proposed", plane=plane, rate_hz=rate_hz, omega_hat=w,
                     design=design)
    return spectral_radius(fl.closed().A)


def analyze(
    vehicle: Vehicle, *, times: Sequence[float] | None = None,
    modes: Sequence[str] = LINEAR_MODES, plane: str = "pitch", rate_hz: float = 500.0,
    bound: float = FREQ_ERROR_BOUND, design: ProposedDesign = DEFAULT_DESIGN,
    with_l1: bool = True,
) -> list[dict]:
    """One record per flight-time point and mode (``flv-ros analyze --json``)."""
    records = []
    for t in vehicle.times if times is None else times:
        for mode in modes:
            fl = frozen_loop(vehicle, float(t), mode, plane=plane, rate_hz=rate_hz,
                             design=design)
            m = margins(fl.loop(rigid=True))
            rec = {
                "t": float(t), "mode": mode, "plane": plane,
                "gain_margin_db": m.gain_margin_db,
                "phase_margin_deg": m.phase_margin_deg,
                "delay_margin_s": m.delay_margin_s,
                "crossover_rad_s": m.crossover_rad_s,
                "flexible_spectral_radius": spectral_radius(fl.closed().A),
                "modal_damping": modal_damping(fl).tolist(),
            }
            if mode == "proposed" and with_l1:
                norm, sums, steps, tail = l1_norm(l1_loop(fl, design))
                rho, _ = structured_l1(sums)
                lcl = np.asarray(FREQ_ERROR_BOUND_CL)
                rho_cl = float(max(abs(np.linalg.eigvals(lcl[:, None] * np.asarray(sums)))))
                rec.update({
                    "l1_norm": norm, "l1_bound_L": bound, "l1_margin": 1.0 - norm * bound,
                    "l1_entrywise": sums.tolist(), "l1_structured": rho,
                    "l1_structured_margin": 1.0 - rho * bound,
                    "l1_eps_star": 1.0 / rho,
                    "l1_structured_margin_20db": 1.0 - rho * FREQ_ERROR_BOUND_20DB,
                    "l1_bound_cl": list(FREQ_ERROR_BOUND_CL),
                    "l1_structured_margin_cl": 1.0 - rho_cl,
                    "eps_check_cl_spectral_radius": max(
                        eigen_check_eps(vehicle, float(t), lcl * np.array(sg), plane=plane,
                                        rate_hz=rate_hz, design=design) for sg in CL_CORNERS),
                    "l1_steps": steps, "l1_tail_bound": tail,
                    "eps_check_spectral_radius": max(
                        eigen_check_eps(vehicle, float(t), e, plane=plane, rate_hz=rate_hz,
                                        design=design) for e in (-bound, bound)),
                })
            records.append(rec)
    none = {r["t"]: r["phase_margin_deg"] for r in records if r["mode"] == "none"}
    for r in records:
        if r["t"] in none:
            r["pm_cost_deg"] = none[r["t"]] - r["phase_margin_deg"]
    return records
