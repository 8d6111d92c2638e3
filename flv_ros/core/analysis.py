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

L1 small-gain theorem (the form used).  If G is a stable LTI discrete system and Delta a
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
variation, does not pass (rho 3.6 at t = 0, docs/robustness.md); the FLL moves omega_hat
slowly (tau = 3 s), which a slow-variation argument would need.  The finite acquisition
transient after a first lock (up to 10.7 % within 10 s) is outside L.

The bound L (:mod:`flv_ros.core.freq_bound`, ``data/freq_error_bound.yaml``).  eps is
the error of the frequency the controller demodulates at (``omega_used``, modes whose
component is on), from ``ACQUISITION_S`` = 4 s after the component first came on (the
acquisition transient of a first lock is a finite excursion outside the frozen-error
theorem).  The check at flight time t_k needs the error the controller makes near t_k, so
L is a table L_j(t_k), measured on the controller itself by ``flv-ros bound``
(:mod:`flv_ros.tools.bound_cmd`): per point the max over the frozen run at t_k, the two
time-varying runs over the adjacent flight segments, the whole-flight run scored over
those segments and the default scenario where it passes, seeds 0-19, both planes, rounded
up to the next half percent at least 0.4 points above.  With it the check is met at all
nine points (+0.103 ... +0.289).  The pooled bound (the max over the table,
``FREQ_ERROR_BOUND_CL``) is what the check needs when the flight time is unknown; it is
met at 0-110 s only (docs/robustness.md).  The maxima are tails of a few runs, so L is a
measured envelope, not a proof; ``tests/test_used_frequency.py`` holds the table on seed
1 (all the cases of ``flv-ros bound``).

First-order check (kept: ``l1_first_order_*``, ``l1_structured*``).  T_j(eps) = T_j(0) +
eps M_j, M_j = dT/d eps_j (state space [[A, A'], [0, A]], central differences); G: v (3, at
the actuator input) -> z = (M_1 q_T, M_2 q_T, M_3 q_T) closed loop, Delta = diag(eps_j);
unscaled ||G||_L1 and the Perron root rho(N) (N = n 1^T, rho = sum_i n_i).  It neglects
O(eps^2) and, adding the three channels' norms, the combination at the one actuator.

L1 norm.  From the impulse response with a rigorous tail bound, :func:`l1_norm` (block
powers, ||A^c||_2 <= 1/2); summed until the tail is <= 1e-6 of the norm.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import fft as sp_fft
from scipy.fft import next_fast_len
from scipy.optimize import brentq

from flv_ros.core.freq_bound import FrequencyErrorBound, load_bound
from flv_ros.core.linear_loop import (
    LINEAR_MODES,
    FrozenLoop,
    StateSpace,
    closed_loop,
    controller_ss,
    frozen_loop,
    parallel,
    proposed_component_ss,
    series,
)
from flv_ros.core.vehicle import Vehicle
from flv_ros.core.vibration import DEFAULT_DESIGN, ProposedDesign

FREQ_ERROR_BOUND = 0.03  # the estimator's verified relative error bound at 0 dB (issue 3)
FREQ_ERROR_BOUND_20DB = 0.005  # the verified steady bound at 20 dB band SNR (issue 3)
# closed-loop steady bound of the controller's frequency per mode, measured with the
# zeta_t = (0.05, 0.04, 0.022) design (docs/vibration.md): kept for comparison
FREQ_ERROR_BOUND_CL_OLD = (0.07, 0.045, 0.025)
# the pooled L of the L1 check, the max over the flight of the table L_j(t_k)
# (data/freq_error_bound.yaml, ``flv-ros bound --seeds 20``: 380 runs x 2 planes, max
# 7.59 / 6.72 / 5.52 %, rounded up to the next half percent at least 0.4 points above);
# what the check needs when the flight time is not known.  The analysis uses the table.
# Before the first-lock refinement the pooled max was 13.84 / 7.82 / 5.46 %.
FREQ_ERROR_BOUND_CL = (0.08, 0.075, 0.06)
# the acquisition transient after a mode's component first comes on, left out of L (s)
ACQUISITION_S = 4.0
L1_GRID = 5  # points per axis of the eps box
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


def _impulse_blocks(A: np.ndarray, B: np.ndarray,
                    block: int) -> tuple[np.ndarray, np.ndarray, int, float]:
    """Blocks of the impulse response's state part, shared by the L1 norm and the
    impulse response: X = [B, A B, ..., A^(c-1) B] (columns (k, j)), P = A^c with c a
    power of two >= ``block`` and ||P||_2 <= 1/2, and q = ||P||_2 (the tail's ratio)."""
    if np.max(np.abs(np.linalg.eigvals(A))) >= 1.0:
        raise ValueError("system is not stable (spectral radius >= 1)")
    X = B.astype(float).copy()
    P = A.astype(float).copy()
    c = 1
    while c < block or np.linalg.norm(P, 2) > 0.5:
        X = np.hstack([X, P @ X])
        P = P @ P
        c *= 2
    return X, P, c, float(np.linalg.norm(P, 2))


def l1_norm(ss: StateSpace, *, tail_rel: float = L1_TAIL_REL, block: int = 1024,
            max_steps: int = 50_000_000) -> tuple[float, np.ndarray, int, float]:
    """l1 norm of a stable discrete system's impulse response (module docstring, "L1 norm").

    The impulse response g_0 = D, g_k = C A^(k-1) B is summed in blocks of c steps,
    X_{b+1} = A^c X_b, with c a power of two (>= ``block``) such that q = ||A^c||_2 <= 1/2.
    After the blocks summed so far, the rest is bounded by (rigorous for any A, also
    non-normal or defective, unlike a modal bound)::

        sum_{k >= K} |g_ij[k]| <= ||c_i||_2 sum_{x in X_b} ||x_j||_2 / (1 - q)

    (X_b the next block's states x_K .. x_{K+c-1} of input j; every later block is A^c
    times the previous one).  Summation stops when the largest row of the bound is
    <= ``tail_rel`` times the norm.

    Parameters
    ----------
    ss : StateSpace
        Stable discrete system (spectral radius < 1).
    tail_rel : float
        Relative bound on the truncated tail.
    block, max_steps : int
        Minimum block length and the step limit (the bound is reported either way).

    Returns
    -------
    norm : float
        max_i sum_j sum_k |g_ij[k]| (the l-infinity induced gain).
    sums : numpy.ndarray
        Entry-wise sums, shape (n_out, n_in).
    steps : int
        Number of impulse-response samples summed after g_0.
    tail : float
        Bound on the largest row of the truncated tail.
    """
    A, B, C, D = ss.A, ss.B, ss.C, ss.D
    sums = np.abs(D).astype(float)
    n, m = A.shape[0], B.shape[1]
    if n == 0:
        return float(sums.sum(axis=1).max()), sums, 0, 0.0
    X, P, c, q = _impulse_blocks(A, B, block)
    c_norm = np.linalg.norm(C, axis=1)
    steps = 0
    while True:
        sums += np.abs(C @ X).reshape(C.shape[0], c, m).sum(axis=1)
        steps += c
        X = P @ X
        x_norm = np.linalg.norm(X, axis=0).reshape(c, m).sum(axis=0)
        tail = float((c_norm[:, None] * x_norm[None, :]).sum(axis=1).max() / (1.0 - q))
        norm = float(sums.sum(axis=1).max())
        if tail <= tail_rel * norm or steps >= max_steps:
            return norm, sums, steps, tail


def impulse_response(ss: StateSpace, *, tail_rel: float = 1e-9, block: int = 1024,
                     max_steps: int = 50_000_000) -> tuple[np.ndarray, np.ndarray]:
    """Impulse response g[0..K] (shape (K+1, n_out, n_in)) and the bound on each entry's
    tail sum_{k>K} |g_ij[k]| (shape (n_out, n_in)), same blocks and bound as
    :func:`l1_norm`; stops when the largest row of the bound is <= ``tail_rel`` times the
    largest row sum."""
    A, B, C, D = ss.A, ss.B, ss.C, ss.D
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    if n == 0:
        return D[None].astype(float), np.zeros((p, m))
    X, P, c, q = _impulse_blocks(A, B, block)
    c_norm = np.linalg.norm(C, axis=1)
    out = [D[None].astype(float)]
    sums = np.abs(D).astype(float)
    steps = 0
    while True:
        g = (C @ X).reshape(p, c, m).transpose(1, 0, 2)
        out.append(g)
        sums += np.abs(g).sum(axis=0)
        steps += c
        X = P @ X
        x_norm = np.linalg.norm(X, axis=0).reshape(c, m).sum(axis=0)
        tail = c_norm[:, None] * x_norm[None, :] / (1.0 - q)
        if (tail.sum(axis=1).max() <= tail_rel * sums.sum(axis=1).max()
                or steps >= max_steps):
            return np.concatenate(out, axis=0), tail


class FactoredLoop:
    """||Delta S||_L1 for many Delta (2 -> 1) and one S (1 -> 2), by convolving impulse
    responses: h = sum_i h_Delta,i * s_i.  With the truncated responses (sums n, tails t)
    the truncation error of the norm is at most
    sum_i [(n_Delta,i + t_Delta,i) t_s,i + t_Delta,i (n_s,i + t_s,i)], which is added:
    the value returned is an upper bound."""

    def __init__(self, S: StateSpace, *, tail_rel: float = 1e-9):
        self.s, self.s_tail = impulse_response(S, tail_rel=tail_rel)
        self.s_sum = np.abs(self.s).sum(axis=0)[:, 0]  # (n_y,)
        self.s_tail = self.s_tail[:, 0]
        self.tail_rel = tail_rel
        self._n = 0
        self._sf = None

    def _s_fft(self, n_delta: int) -> tuple[int, np.ndarray]:
        need = self.s.shape[0] + n_delta - 1
        if self._sf is None or need > self._n:
            self._n = next_fast_len(self.s.shape[0] + max(n_delta, 16384), real=True)
            self._sf = sp_fft.rfft(self.s[:, :, 0], n=self._n, axis=0)
        return self._n, self._sf

    def norm(self, delta: StateSpace) -> tuple[float, float]:
        """(upper bound of ||delta S||_L1, its truncation allowance)."""
        hd, td = impulse_response(delta, tail_rel=self.tail_rel)
        hd, td = hd[:, 0, :], td[0]  # (K, n_y), (n_y,)
        nd = np.abs(hd).sum(axis=0)
        n, sf = self._s_fft(hd.shape[0])
        h = sp_fft.irfft((sp_fft.rfft(hd, n=n, axis=0) * sf).sum(axis=1), n=n)
        h = h[:self.s.shape[0] + hd.shape[0] - 1]
        err = float(np.sum((nd + td) * self.s_tail + td * (self.s_sum + self.s_tail)))
        return float(np.abs(h).sum()) + err, err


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
    bound: FrequencyErrorBound | Sequence[float] | float | None = None,
    design: ProposedDesign = DEFAULT_DESIGN, with_l1: bool = True, n_grid: int = L1_GRID,
) -> list[dict]:
    """One record per flight-time point and mode (``flv-ros analyze --json``).

    ``bound``: L of the exact frozen-error L1 check, whose result is ``l1_norm`` /
    ``l1_margin`` (``l1_bound``: the L used at that point): a table L_j(t)
    (:class:`~flv_ros.core.freq_bound.FrequencyErrorBound`; default ``None``: the packaged
    measured table), or one L per mode (or one value for all) at every point.  The
    first-order check of the earlier analysis is kept as ``l1_first_order_*`` (at the
    estimator's 3 %) and ``l1_structured*``.
    """
    table = load_bound() if bound is None else bound
    records = []
    for t in vehicle.times if times is None else times:
        L = np.asarray(table.at(float(t)) if isinstance(table, FrequencyErrorBound)
                       else np.broadcast_to(np.asarray(table, dtype=float), (3,)), dtype=float)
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
                ex = exact_l1(fl, L, design, n_grid=n_grid)
                fo_norm, sums, steps, tail = l1_norm(l1_loop(fl, design))
                rho, _ = structured_l1(sums)
                rho_l = float(max(abs(np.linalg.eigvals(L[:, None] * np.asarray(sums)))))
                rec.update({
                    # the defended formulation: exact frozen error, loop gain at the actuator
                    "l1_norm": ex.sup_bound, "l1_margin": ex.margin,
                    "l1_bound": L.tolist(),
                    "l1_grid_max": ex.grid_max, "l1_worst_eps": list(ex.worst_eps),
                    "l1_interp_remainder": ex.remainder,
                    "l1_resolve_term": ex.resolve_term,
                    "l1_tail_rel": ex.tail,
                    "l1_grid_spectral_radius": float(ex.spectral_radius.max()),
                    "l1_grid_points": int(ex.grid.size),
                    "l1_two_factor": list(ex.nominal_two_factor),
                    # the first-order formulation (v -> z = dT/d eps q_T, Delta = diag eps)
                    "l1_first_order_norm": fo_norm,
                    "l1_first_order_margin_3pct": 1.0 - fo_norm * FREQ_ERROR_BOUND,
                    "l1_entrywise": sums.tolist(), "l1_structured": rho,
                    "l1_structured_margin": 1.0 - rho * FREQ_ERROR_BOUND,
                    "l1_eps_star": 1.0 / rho,
                    "l1_structured_margin_20db": 1.0 - rho * FREQ_ERROR_BOUND_20DB,
                    "l1_structured_margin_cl": 1.0 - rho_l,
                    "l1_steps": steps, "l1_tail_bound": tail,
                    "eps_check_spectral_radius": max(
                        eigen_check_eps(vehicle, float(t), e, plane=plane, rate_hz=rate_hz,
                                        design=design)
                        for e in (-FREQ_ERROR_BOUND, FREQ_ERROR_BOUND)),
                })
            records.append(rec)
    none = {r["t"]: r["phase_margin_deg"] for r in records if r["mode"] == "none"}
    for r in records:
        if r["t"] in none:
            r["pm_cost_deg"] = none[r["t"]] - r["phase_margin_deg"]
    return records
