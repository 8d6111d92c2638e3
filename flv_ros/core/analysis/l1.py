r"""L1 small-gain theorem (the form used).  If G is a stable LTI discrete system and Delta a
causal operator with l-infinity induced gain gamma (for a nonlinear one: Lipschitz constant
gamma), the loop v = Delta G v + r is l-infinity stable when ||G||_L1 gamma < 1, where
||G||_L1 = max_i sum_j sum_k |g_ij[k]| is the induced gain of G (the discrete counterpart of
int |g(t)| dt).  When Delta is LTI too, the loop operator Delta G is one stable LTI system
and ||Delta G||_L1 < 1 suffices (Neumann series of (I - Delta G)^-1); it is never larger
than the product ||Delta||_L1 ||G||_L1.  With a diagonal Delta = diag(delta_j), any
positive diagonal D gives the same loop (D Delta D^-1 = Delta), so rho(N) gamma < 1 with N
the entry-wise norms suffices (Perron root = inf over D of the scaled row sums).

Exact frozen error (the check of ``l1_norm`` / ``l1_margin``).  The loop: the frozen
plant P (exact discrete, with bending) and the proposed controller K(omega_hat)
(:func:`flv_ros.core.linear_loop.controller_ss`: high-pass, the three joint components,
the crossover gain correction; every one of c_j, a_j, the demodulation frequency and the
correction depends on all three omega_hat).  The nominal is K_0 = K(omega), the correct
estimates; S = (I - P K_0)^-1 P maps v added at the actuator input to y = (q_T, theta_T)
(stable: eigenvalues).  The uncertainty is the frequency error the controller works with,
omega_hat_j = omega_j (1 + eps_j), frozen (constant), |eps_j| <= L_j, and it enters as

    Delta_eps = K(omega_hat) - K(omega)      (exact, LTI, stable: |poles| = 1 - a_j < 1)

so that the loop with the wrong estimates is exactly the nominal loop closed with
v = Delta_eps y.  The loop operator at the actuator input is H_eps = Delta_eps S (1 x 1)
and the check is

    sup_{|eps_j| <= L_j} ||H_eps||_L1 < 1,    margin 1 - sup ||H_eps||_L1.

No first-order expansion: Delta_eps is the whole change of the controller.  The sup over
the box is bounded on an n^3 grid (default n = 5, spacing h_j = L_j / 2) plus the
multilinear interpolation remainder, ||f - I f|| <= sum_j (h_j^2 / 8) sup ||d^2 f/d eps_j^2||,
with h_j^2 d^2 f / d eps_j^2 estimated by the largest second difference
||(K(eps + h_j e_j) - 2 K(eps) + K(eps - h_j e_j)) S||_L1 on the grid lines (an estimate,
not a certified sup).  The controller re-solves its gains only when omega_hat moved by
more than ``resolve_tol`` (0.2 %): its gains may sit at omega_g = omega_hat (1 + eta),
|eta_j| <= tol; that adds sum_j ||(K(eta = +tol e_j) - K(eta = -tol e_j)) S||_L1 / 2
(first order in eta, at eps = 0).  ``l1_norm`` = grid max + remainder + this term.  The
norms ||Delta S||_L1 are computed from the convolution of the two impulse responses
(:class:`FactoredLoop`, truncation allowance added), checked against :func:`l1_norm` of the
series connection.

What it proves and what it does not.  Every frozen loop with |eps_j| <= L_j is stable (a
continuum, which the eigenvalue checks on the grid only sample).  It does not cover a
time-varying eps(t): the controller with a moving omega_hat is an LTV system (in the
fixed frame its matrices are functions of omega_hat[k], :mod:`flv_ros.core.vibration`),
and an exact LFT of that memoryless parameter dependence, which admits arbitrarily fast
variation, does not pass (docs/robustness.md); the estimator's FLL moves omega_hat
slowly (time constant ``TrackerDesign.fll_tau_s``, 6 s by default,
:mod:`flv_ros.core.subband.tracker`), which a slow-variation argument would need.
The finite acquisition transient after a first lock is outside L.

The bound L (:mod:`flv_ros.core.freq_bound`, ``data/freq_error_bound.yaml``).  eps is
the error of the frequency the controller demodulates at (``omega_used``, modes whose
component is on), from ``ACQUISITION_S`` = 4 s after the component first came on (the
acquisition transient of a first lock is a finite excursion outside the frozen-error
theorem).  The check at flight time t_k needs the error the controller makes near t_k, so
L is a table L_j(t_k), measured on the controller itself by ``flv-ros bound``
(:mod:`flv_ros.tools.bound_cmd`): per point the max over the frozen run at t_k, the two
time-varying runs over the adjacent flight segments, the whole-flight run scored over
those segments and the default scenario where it passes, seeds 0-19, both planes, rounded
up to the next half percent at least 0.4 points above (the check's margins per point:
docs/robustness.md).  The pooled bound (the max over the table,
``FREQ_ERROR_BOUND_CL``) is what the check needs when the flight time is unknown; it is
met at 0-110 s only (docs/robustness.md).  The maxima are tails of a few runs, so L is a
measured envelope, not a proof; ``tests/test_used_frequency.py`` holds the table on seed
1 (all the cases of ``flv-ros bound``).

First-order check (kept: ``l1_first_order_*``, ``l1_structured*``).  T_j(eps) = T_j(0) +
eps M_j, M_j = dT/d eps_j (state space [[A, A'], [0, A]], central differences); G: v (3, at
the actuator input) -> z = (M_1 q_T, M_2 q_T, M_3 q_T) closed loop, Delta = diag(eps_j);
unscaled ||G||_L1 and the Perron root rho(N) (N = n 1^T, rho = sum_i n_i).  It neglects
O(eps^2) and, adding the three channels' norms, the combination at the one actuator.

"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from flv_ros.core.analysis.l1_norm import FactoredLoop, l1_norm
from flv_ros.core.analysis.margins import spectral_radius
from flv_ros.core.linear_loop import (
    FrozenLoop,
    StateSpace,
    closed_loop,
    controller_ss,
    frozen_loop,
    parallel,
    proposed_component_ss,
    series,
)
from flv_ros.core.scenario import DEFAULT_RATE_HZ
from flv_ros.core.vehicle import Vehicle
from flv_ros.core.vibration import DEFAULT_DESIGN, ProposedDesign

FREQ_ERROR_BOUND = 0.03  # the estimator's verified relative error bound at 0 dB (issue 3)
FREQ_ERROR_BOUND_20DB = 0.005  # the verified steady bound at 20 dB band SNR (issue 3)
# the pooled L of the L1 check, the max over the flight of the table L_j(t_k)
# (data/freq_error_bound.yaml, ``flv-ros bound``: the table's measured maxima rounded up
# by freq_bound.round_up_bound; tests/test_freq_bound.py holds the two equal); what the
# check needs when the flight time is not known.  The analysis uses the table.
FREQ_ERROR_BOUND_CL = (0.08, 0.075, 0.06)
# the acquisition transient after a mode's component first comes on, left out of L (s)
ACQUISITION_S = 4.0
L1_GRID = 5  # points per axis of the eps box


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


def controller_at(fl: FrozenLoop, eps, design: ProposedDesign = DEFAULT_DESIGN, *,
                  gains_eps=None) -> StateSpace:
    """The proposed controller K(omega_hat) of ``fl`` at omega_hat_j = omega_j (1 + eps_j).

    ``gains_eps``: relative error of the frequencies the gains were solved at (default
    ``eps``; the controller re-solves only beyond ``design.resolve_tol``)."""
    w0 = np.asarray(fl.model.omega, dtype=float)
    w = w0 * (1.0 + np.asarray(eps, dtype=float))
    wg = None if gains_eps is None else w0 * (1.0 + np.asarray(gains_eps, dtype=float))
    return controller_ss("proposed", fl.model, fl.servo, fl.gains, fl.dt, omega_hat=w,
                         design=design, omega_c=fl.omega_c, omega_gains=wg)


def _combination(terms: Sequence[tuple[float, StateSpace]]) -> StateSpace:
    """sum_i w_i K_i (same inputs, outputs added)."""
    out: StateSpace | None = None
    for w, k in terms:
        ss = StateSpace(k.A, k.B, w * k.C, w * k.D, k.dt)
        out = ss if out is None else parallel(out, ss)
    return out


def frequency_error_loop(fl: FrozenLoop, eps, design: ProposedDesign = DEFAULT_DESIGN, *,
                         gains_eps=None, nominal: StateSpace | None = None) -> StateSpace:
    """The loop operator H_eps = Delta_eps S at the actuator input (module docstring).

    S: v -> y = (q_T, theta_T), the nominal closed loop (``fl``'s controller, correct
    estimates) with v added to the command; Delta_eps = K(omega_hat) - K(omega)."""
    k0 = fl.ctrl if nominal is None else nominal
    delta = _combination([(1.0, controller_at(fl, eps, design, gains_eps=gains_eps)),
                          (-1.0, k0)])
    return series(closed_loop(fl.plant, k0), delta)


@dataclass(frozen=True)
class ExactL1:
    """The exact frozen-error small-gain check over the box |eps_j| <= L_j."""

    bound: tuple[float, float, float]
    grid: np.ndarray  # (n, n, n) ||H_eps||_L1 on the grid eps = L * g
    grid_max: float
    worst_eps: tuple[float, float, float]
    remainder: float  # interpolation remainder (1/8) sum_j max ||second difference_j||
    resolve_term: float  # gains solved within resolve_tol of omega_hat
    sup_bound: float  # grid_max + remainder + resolve_term: the reported ||.||_L1
    spectral_radius: np.ndarray  # (n, n, n) exact frozen closed loops on the grid
    tail: float  # largest relative tail bound of the sums
    nominal_two_factor: tuple[float, float]  # (||S||_L1, max_grid ||Delta_eps||_L1)

    @property
    def margin(self) -> float:
        return 1.0 - self.sup_bound


def exact_l1(fl: FrozenLoop, bound: Sequence[float] = FREQ_ERROR_BOUND_CL,
             design: ProposedDesign = DEFAULT_DESIGN, *, n_grid: int = 5) -> ExactL1:
    """sup over |eps_j| <= L_j of ||H_eps||_L1 (module docstring, "Exact frozen error").

    The norms are computed as ||Delta S||_L1 from the convolution of the two impulse
    responses (:class:`FactoredLoop`, an upper bound with the truncation allowance added)."""
    if n_grid < 3 or n_grid % 2 == 0:
        raise ValueError("n_grid must be odd and >= 3")
    L = np.asarray(bound, dtype=float)
    g = np.linspace(-1.0, 1.0, n_grid)
    S = closed_loop(fl.plant, fl.ctrl)
    fac = FactoredLoop(S)
    ctrl = {}

    def k_at(idx: tuple[int, ...]) -> StateSpace:
        if idx not in ctrl:
            ctrl[idx] = controller_at(fl, L * g[list(idx)], design)
        return ctrl[idx]

    grid = np.zeros((n_grid,) * 3)
    rho = np.zeros((n_grid,) * 3)
    errs = [0.0]
    d_max = 0.0
    centre = (n_grid // 2,) * 3
    for idx in np.ndindex(*grid.shape):
        k = k_at(idx)
        rho[idx] = spectral_radius(closed_loop(fl.plant, k).A)
        if idx == centre:
            continue
        delta = _combination([(1.0, k), (-1.0, fl.ctrl)])
        norm, err = fac.norm(delta)
        grid[idx] = norm
        errs.append(err / max(norm, 1e-300))
        if all(i in (0, n_grid - 1) for i in idx):  # two-factor comparison: corners
            d_max = max(d_max, l1_norm(delta)[0])
    second = np.zeros(3)
    for j in range(3):
        for idx in np.ndindex(*grid.shape):
            if idx[j] in (0, n_grid - 1):
                continue
            up, dn = list(idx), list(idx)
            up[j] += 1
            dn[j] -= 1
            d2 = _combination([(1.0, k_at(tuple(up))), (1.0, k_at(tuple(dn))),
                               (-2.0, k_at(idx))])
            second[j] = max(second[j], fac.norm(d2)[0])
    remainder = float(second.sum() / 8.0)
    tol = design.resolve_tol
    res = 0.0
    for j in range(3):
        e = np.zeros(3)
        e[j] = tol
        d = _combination([(0.5, controller_at(fl, np.zeros(3), design, gains_eps=e)),
                          (-0.5, controller_at(fl, np.zeros(3), design, gains_eps=-e))])
        res += fac.norm(d)[0]
    i_max = np.unravel_index(int(np.argmax(grid)), grid.shape)
    gmax = float(grid[i_max])
    return ExactL1(
        bound=tuple(float(x) for x in L), grid=grid, grid_max=gmax,
        worst_eps=tuple(float(x) for x in L * g[list(i_max)]), remainder=remainder,
        resolve_term=float(res), sup_bound=gmax + remainder + float(res),
        spectral_radius=rho, tail=float(max(errs)),
        nominal_two_factor=(float(fac.s_sum.max() + fac.s_tail.max()), d_max),
    )


def eigen_check_eps(vehicle: Vehicle, t: float, eps, *, plane: str = "pitch",
                    rate_hz: float = DEFAULT_RATE_HZ,
                    design: ProposedDesign = DEFAULT_DESIGN) -> float:
    """Spectral radius of the flexible proposed loop with omega_hat_j = omega_j (1 + eps_j)
    (``eps`` a number or one per mode)."""
    w = vehicle.at(t).plane(plane).omega * (1.0 + np.asarray(eps, dtype=float))
    fl = frozen_loop(vehicle, t, "proposed", plane=plane, rate_hz=rate_hz, omega_hat=w,
                     design=design)
    return spectral_radius(fl.closed().A)

