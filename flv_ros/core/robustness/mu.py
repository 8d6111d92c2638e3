r"""D-scaled upper bound of the structured singular value of a frozen loop's LFT.

The LFT (first order in the real parameters).  At the nominal point u_0 (no extra delay)
the closed-loop matrix is A_0 = A(u_0); each active real coordinate i of the box enters
through the central difference A_i = (A(u_0 + h e_i) - A(u_0 - h e_i)) / (2h), so that

    A(u) ~ A_0 + sum_i u_i A_i = A_0 + U Delta V,     A_i = U_i V_i (truncated SVD, rank r_i)

with Delta = diag(u_i I_{r_i}), |u_i| <= 1.  This is exact where the loop is affine in u
(the sensitivities sigma, K f enter C and B linearly, M_alpha and Z_alpha the continuous A
linearly) and a first-order model elsewhere (omega, zeta through the zero-order hold,
omega_hat through the controller): the bound covers that model, not the nonlinear box,
which is why the search and the bound are compared point by point.  The extra delay
(0 ... k ticks, k = delay_max / dt) is one complex block at the actuator input: the
command is multiplied by z^{-m}, m in [0, k], whose value at z = e^{j theta} lies in the
disc 1 + W(theta) delta_c, |delta_c| <= 1, W = |1 - e^{-j theta k}| (2 beyond theta k = pi),
exact for whole-tick delays.  With z = e^{j theta}::

    M(theta) = [V; W C_u] (z I - A_0)^{-1} [U, B_u]        (C_u: the command, B_u: the plant input)

and the loop is stable for every Delta in the (complexified) set when A_0 is stable and
mu_Delta(M(theta)) < 1 for all theta (the small-mu theorem, discrete time).

The upper bound.  For any D = diag(d_i I_{r_i}) > 0 commuting with Delta,
mu(M) <= sigma_max(D M D^{-1}).  At each grid point D starts from the Perron scaling of
the block-norm matrix N_ij = ||M_ij|| (Frobenius over the whole grid in one stacked
step, the spectral norm at refined points; d_i = sqrt(y_i / x_i), x and y its right and
left Perron vectors), and at the grid points that set the peak it is refined by a BFGS
minimisation of log sigma_max(D M D^{-1}) over log d (d_1 = 1), until the peak sits at a
refined point.  Every D gives a valid bound, so the peak over the grid is an upper bound
of max_theta mu on the grid (not between grid points; the grid holds the pole angles of
A_0).  It treats the real parameters as complex (no G-scaling), which only adds
conservatism.  ``mu_dg_at_peak``: at the frequency of that peak only, the SLICOT AB13MD
bound (slycot; D and G scaling, Fan, Tits and Doyle 1991), each repeated real block
relaxed to independent real scalars (a larger set, so still an upper bound of mu
there); G scaling uses that the parameters are real.  It costs ~3 s per call, too much
for the whole grid, so it measures the complex relaxation at one frequency and is not a
peak over frequency.  For at most three full complex blocks the D-scaled bound equals
mu (Doyle 1982), which is what the test checks against an eigenvalue search.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from flv_ros.core.robustness.box import PARAMS
from flv_ros.core.robustness.evaluate import LoopEvaluator
from flv_ros.core.robustness.search import nominal_point

SVD_TOL = 1e-9


def block_slices(sizes: Sequence[int]) -> list[slice]:
    edges = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]


def _scaled_norm(M: np.ndarray, d: np.ndarray, sl: list[slice]) -> float:
    dv = np.concatenate([np.full(s.stop - s.start, di) for s, di in zip(sl, d, strict=True)])
    return float(np.linalg.norm(dv[:, None] * M / dv[None, :], 2))


def perron_scaling(M: np.ndarray, sizes: Sequence[int]) -> np.ndarray:
    """d_i = sqrt(y_i / x_i) from the Perron vectors of the block-norm matrix."""
    sl = block_slices(sizes)
    N = np.array([[np.linalg.norm(M[a, b], 2) for b in sl] for a in sl]) + 1e-14
    lam, x = np.linalg.eig(N)
    lt, y = np.linalg.eig(N.T)
    x = np.abs(x[:, np.argmax(lam.real)].real) + 1e-300
    y = np.abs(y[:, np.argmax(lt.real)].real) + 1e-300
    d = np.sqrt(y / x)
    return d / d[0]


def mu_upper(M: np.ndarray, sizes: Sequence[int], *, refine: bool = True) -> float:
    """inf_D sigma_max(D M D^-1) (Perron start, BFGS over log d when ``refine``)."""
    sl = block_slices(sizes)
    d0 = perron_scaling(M, sizes)
    best = min(_scaled_norm(M, d0, sl), float(np.linalg.norm(M, 2)))
    if refine and len(sizes) > 1:
        def f(x):
            return np.log(_scaled_norm(M, np.exp(np.concatenate([[0.0], x])), sl))
        res = minimize(f, np.log(d0[1:]), method="BFGS", options={"gtol": 1e-7})
        best = min(best, float(np.exp(res.fun)))
    return best


def slicot_bound(M: np.ndarray, sizes: Sequence[int], real: Sequence[bool]) -> float:
    """The D-G upper bound of SLICOT AB13MD (Fan, Tits and Doyle 1991) via slycot, each
    repeated real block relaxed to independent real 1 x 1 blocks (a larger set, so still
    an upper bound of the repeated-real mu), each complex block full."""
    from slycot import ab13md

    nblock, itype = [], []
    for r, is_real in zip(sizes, real, strict=True):
        nblock += [1] * r if is_real else [r]
        itype += [1] * r if is_real else [2]
    bound, _, _, _ = ab13md(np.asarray(M, dtype=complex), np.array(nblock), np.array(itype))
    return float(bound)


def perron_bound_batch(M: np.ndarray, sizes: Sequence[int]) -> np.ndarray:
    """sigma_max(D M D^-1) at the Perron scaling of the Frobenius block norms, per
    matrix of the stack M (n, m, m); every D gives an upper bound of mu."""
    sl = block_slices(sizes)
    N = np.stack([np.stack([np.sqrt(np.sum(np.abs(M[:, a, b]) ** 2, axis=(1, 2)))
                            for b in sl], axis=-1) for a in sl], axis=1) + 1e-14
    lam, x = np.linalg.eig(N)
    lt, y = np.linalg.eig(np.swapaxes(N, 1, 2))
    pick = np.argmax(lam.real, axis=1)
    pick_t = np.argmax(lt.real, axis=1)
    r = np.arange(M.shape[0])
    x = np.abs(x[r, :, pick].real) + 1e-300
    y = np.abs(y[r, :, pick_t].real) + 1e-300
    d = np.sqrt(y / x)
    dv = np.repeat(d, np.asarray(sizes), axis=1)  # (n, m)
    scaled = dv[:, :, None] * M / dv[:, None, :]
    return np.minimum(np.linalg.norm(scaled, 2, axis=(1, 2)), np.linalg.norm(M, 2, axis=(1, 2)))


def lft_matrix(A0: np.ndarray, U: np.ndarray, V: np.ndarray, theta: np.ndarray,
               weight=None) -> np.ndarray:
    """M(theta) = W V (e^{j theta} I - A0)^-1 U, stacked (n_theta, m, m)."""
    n = A0.shape[0]
    z = np.exp(1j * np.atleast_1d(theta))
    X = np.linalg.solve(z[:, None, None] * np.eye(n)[None] - A0[None],
                        np.broadcast_to(U, (z.size, *U.shape)).astype(complex))
    M = V[None] @ X
    return M if weight is None else weight[:, :, None] * M


def mu_peak(A0: np.ndarray, U: np.ndarray, V: np.ndarray, sizes: Sequence[int],
            theta: np.ndarray, weight=None) -> tuple[float, float]:
    """(peak of the D-scaled bound over ``theta``, its theta) of M = V (zI - A0)^-1 U.

    ``weight(theta)``: optional (n_theta, n_rows) row weights of M (the delay block)."""
    M = lft_matrix(A0, U, V, theta, weight)
    coarse = perron_bound_batch(M, sizes)
    done = np.zeros(theta.size, dtype=bool)
    while True:
        k = int(np.argmax(coarse))
        if done[k]:
            return float(coarse[k]), float(theta[k])
        coarse[k] = min(coarse[k], mu_upper(M[k], sizes, refine=True))
        done[k] = True


@dataclass(frozen=True)
class LoopLFT:
    """A_0, the block factors and the block sizes of one frozen loop (module docstring)."""

    A0: np.ndarray
    U: np.ndarray
    V: np.ndarray
    sizes: tuple[int, ...]
    names: tuple[str, ...]
    delay_ticks: float


def loop_lft(ev: LoopEvaluator, *, h: float = 1e-4) -> LoopLFT:
    """The first-order LFT of ``ev``'s loop about its nominal point (module docstring)."""
    u0 = nominal_point(ev)
    cl0, _ = ev.closed(u0)
    A0 = cl0.A
    Us, Vs, sizes, names = [], [], [], []
    for i, (name, on) in enumerate(zip(PARAMS, ev.active, strict=True)):
        if not on or name == "delay":
            continue
        up, dn = u0.copy(), u0.copy()
        up[i] += h
        dn[i] -= h
        Ai = (ev.closed(up)[0].A - ev.closed(dn)[0].A) / (2.0 * h)
        uu, s, vt = np.linalg.svd(Ai)
        r = int(np.sum(s > SVD_TOL * max(s[0], 1e-300)))
        if r == 0:
            continue
        Us.append(uu[:, :r] * np.sqrt(s[:r]))
        Vs.append(np.sqrt(s[:r])[:, None] * vt[:r])
        sizes.append(r)
        names.append(name)
    ticks = 0.0
    if ev.active[PARAMS.index("delay")]:
        # command row and plant-input column of the closed loop (linear_loop.closed_loop)
        plant, ctrl = ev.closed_parts(u0)
        cu = np.hstack([ctrl.D @ plant.C, ctrl.C])
        bu = np.vstack([plant.B, np.zeros((ctrl.n_states, 1))])
        Us.append(bu)
        Vs.append(cu.reshape(1, -1))
        sizes.append(1)
        names.append("delay")
        ticks = ev.box.delay_max_s / ev.dt
    return LoopLFT(A0, np.hstack(Us), np.vstack(Vs), tuple(sizes), tuple(names), ticks)


def theta_grid(A0: np.ndarray, n: int = 500) -> np.ndarray:
    """Log grid on (0, pi) plus the angles of A_0's eigenvalues (and +-0.2 % around)."""
    base = np.pi * np.logspace(-4.0, np.log10(0.999), n)
    ang = np.abs(np.angle(np.linalg.eigvals(A0)))
    ang = ang[(ang > base[0]) & (ang < np.pi)]
    return np.unique(np.concatenate([base, ang, ang * 0.998, ang * 1.002]))


def loop_mu(ev: LoopEvaluator, *, n_theta: int = 500, with_dg: bool = False) -> dict:
    """The μ bound record of ``ev``'s loop (nominal unstable: no bound).

    ``with_dg``: also ``mu_dg_at_peak``, the AB13MD bound at the frequency of the
    D-scaled peak (one frequency: a diagnostic of the complex relaxation, not a peak)."""
    lft = loop_lft(ev)
    rho0 = float(np.max(np.abs(np.linalg.eigvals(lft.A0))))
    rec = {"blocks": list(lft.names), "block_sizes": list(lft.sizes),
           "nominal_spectral_radius": rho0}
    if rho0 >= 1.0:
        return {**rec, "mu_peak": None, "note": "nominal loop unstable: no robust stability"}
    theta = theta_grid(lft.A0, n_theta)
    weight = None
    if "delay" in lft.names:
        w = np.where(theta * lft.delay_ticks < np.pi,
                     np.abs(1.0 - np.exp(-1j * theta * lft.delay_ticks)), 2.0)
        weight = np.ones((theta.size, lft.V.shape[0]))
        weight[:, -1] = w
    peak, th = mu_peak(lft.A0, lft.U, lft.V, lft.sizes, theta, weight)
    if with_dg:
        k = int(np.argmin(np.abs(theta - th)))
        m = lft_matrix(lft.A0, lft.U, lft.V, theta[k:k + 1],
                       None if weight is None else weight[k:k + 1])[0]
        rec["mu_dg_at_peak"] = slicot_bound(m, lft.sizes, [n != "delay" for n in lft.names])
    return {**rec, "mu_peak": peak, "mu_peak_rad_s": th / ev.dt,
            "robust_fraction_of_box": 1.0 / peak if peak > 0 else float("inf"),
            "n_theta": int(theta.size)}
