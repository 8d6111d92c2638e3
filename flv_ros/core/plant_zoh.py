r"""The plant's continuous matrices and their exact zero-order-hold discretization.

State per plane (11), exogenous inputs per plane (4)::

    x = [alpha, q, theta, g1, g2, g3, g1', g2', g3', delta, delta'],   w = [alpha_w, d1, d2, d3]
    x' = A x + b_u u + E_w w                                           (:func:`plane_matrices`)

Exact for the linear part: the matrix exponential of the augmented matrix
[[A, b_u, E_w], [0, 0, 0]] over a sub-step h = dt / substeps.  The transport delay
tau = n T + tau_f (n whole ticks, 0 <= tau_f < T) is exact too: over tick k the servo sees
u[k-n-1] during the first tau_f seconds and u[k-n] afterwards, so per sub-step i::

    x+ = Phi x + Gamma_old,i u[k-n-1] + Gamma_new,i u[k-n] + Gamma_w w[k] = step_i [x; v]

with Gamma_old,i / Gamma_new,i the input integrals over the parts of the sub-step before
and after tau_f (one more exponential for the sub-step that contains it).  Both planes
are stacked block-diagonally (22 states) in one matrix per sub-step.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from flv_ros.core.vehicle import PlaneModel, Servo, VehicleState

NX = 11  # states per plane
NW = 4  # exogenous inputs per plane: alpha_w, d1, d2, d3
I_Q, I_THETA, I_G, I_GDOT, I_DELTA, I_DRATE = 1, 2, slice(3, 6), slice(6, 9), 9, 10
NS = 2 * NX  # states, both planes
# inputs after the states in the stepped vector [x; v]: u[k-n-1] (2), u[k-n] (2), then per
# plane [alpha_w, d1, d2, d3]
O_OLD, O_NEW, O_W = NS, NS + 2, NS + 4


def plane_matrices(model: PlaneModel, servo: Servo) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous (A, b_u, E_w) of one plane: x' = A x + b_u u + E_w [alpha_w, d1..d3]."""
    A = np.zeros((NX, NX))
    A[0:2, 0:2] = model.A
    A[0:2, I_DELTA] = model.B
    A[I_THETA, I_Q] = 1.0
    A[I_G, I_GDOT] = np.eye(3)
    A[I_GDOT, I_G] = -np.diag(model.omega**2)
    A[I_GDOT, I_GDOT] = -np.diag(2.0 * model.zeta * model.omega)
    A[I_GDOT, I_DELTA] = model.kf
    A[I_DELTA, I_DRATE] = 1.0
    A[I_DRATE, I_DELTA] = -servo.omega_n**2
    A[I_DRATE, I_DRATE] = -2.0 * servo.zeta * servo.omega_n
    b_u = np.zeros(NX)
    b_u[I_DRATE] = servo.omega_n**2
    E = np.zeros((NX, NW))
    E[0:2, 0] = model.E_wind
    E[I_GDOT, 1:4] = np.eye(3)
    return A, b_u, E


_NA = NX + 1 + NW  # augmented size: states, u, exogenous inputs
# entries of the augmented matrix [[A, b_u, E], [0, 0, 0]] that depend on the plane model
# (row-major flat indices, in the order of _model_entries); the rest depends on the servo
_MODEL_ENTRIES = np.ravel_multi_index((
    np.array([0, 0, 1, 1, 0, 1, 6, 7, 8, 6, 7, 8, 6, 7, 8, 0, 1]),
    np.array([0, 1, 0, 1, I_DELTA, I_DELTA, 3, 4, 5, 6, 7, 8, I_DELTA, I_DELTA, I_DELTA,
              NX + 1, NX + 1]),
), (_NA, _NA))


def _model_entries(model: PlaneModel) -> np.ndarray:
    """The model-dependent entries, the same values plane_matrices() puts there."""
    return np.concatenate((model.A.ravel(), model.B, -(model.omega**2),
                           -(2.0 * model.zeta * model.omega), model.kf, model.E_wind))


@functools.lru_cache(maxsize=16)
def _augmented_template(servo: Servo) -> np.ndarray:
    """[[A, b_u, E], [0, 0, 0]] (flat) with the model-dependent entries zero."""
    z2, z3 = np.zeros(2), np.zeros(3)
    zero = PlaneModel(A=np.zeros((2, 2)), B=z2, E_wind=z2, omega=z3, zeta=z3, sigma=z3, kf=z3)
    A, b_u, E = plane_matrices(zero, servo)
    M = np.zeros((_NA, _NA))
    M[:NX, :NX], M[:NX, NX], M[:NX, NX + 1:] = A, b_u, E
    M.flat[_MODEL_ENTRIES] = 0.0
    M.flags.writeable = False
    return M.ravel()


def zoh_integral(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{A h}, int_0^h e^{A s} ds B) from one matrix exponential."""
    n, m = A.shape[0], B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = expm(M * h)
    return E[:n, :n], E[:n, n:]


@dataclass(frozen=True)
class Discretization:
    """Per-sub-step matrices for both planes (block diagonal)."""

    phi: np.ndarray  # (22, 22)
    # step[i] = [phi | gamma_i], gamma_i (22, 12) the inputs [u[k-n-1] (2), u[k-n] (2), w (8)]
    step: np.ndarray  # (substeps, 22, 34): one product per sub-step
    omega: np.ndarray  # (2, 3)
    sigma: np.ndarray  # (2, 3)
    modal: np.ndarray  # (2, 2, 3) = [plane][omega, sigma][mode]
    steps: tuple[np.ndarray, ...] = ()  # step[i] as separate arrays (no indexing per tick)
    sigma_list: tuple[float, ...] = ()  # sigma as 6 floats (pitch modes, yaw modes)


def discretize(
    state: VehicleState, *, dt: float, substeps: int, delay_frac: float
) -> Discretization:
    """Exact sub-step matrices at one frozen flight time (see module docstring)."""
    h = dt / substeps
    # both planes' augmented matrices [[A, b_u, E], [0, 0, 0]] (plane_matrices(), built
    # from a per-servo template) in one batched expm: scipy exponentiates each slice
    # exactly as it would alone
    aug = np.empty((2, _NA * _NA))
    aug[:] = _augmented_template(state.servo)
    aug[0, _MODEL_ENTRIES] = _model_entries(state.pitch)
    aug[1, _MODEL_ENTRIES] = _model_entries(state.yaw)
    aug = aug.reshape(2, _NA, _NA)
    ex = expm(aug * h)
    step = np.zeros((substeps, NS, NS + 4 + 2 * NW))
    for p in (0, 1):
        A, b_u = aug[p, :NX, :NX], aug[p, :NX, NX]
        sl = slice(p * NX, (p + 1) * NX)
        ph, g_u = ex[p, :NX, :NX], ex[p, :NX, NX]
        step[:, sl, sl] = ph
        step[:, sl, O_W + p * NW:O_W + (p + 1) * NW] = ex[p, :NX, NX + 1:]
        for i in range(substeps):
            a, b = i * h, (i + 1) * h
            # old input on [a, split), new input on [split, b)
            split = min(max(delay_frac, a), b)
            if split <= a:
                step[i, sl, O_NEW + p] = g_u
            elif split >= b:
                step[i, sl, O_OLD + p] = g_u
            else:
                ph_after, g_after = zoh_integral(A, b_u[:, None], b - split)
                _, g_before = zoh_integral(A, b_u[:, None], split - a)
                step[i, sl, O_OLD + p] = (ph_after @ g_before)[:, 0]
                step[i, sl, O_NEW + p] = g_after[:, 0]
    modal = np.concatenate((state.pitch.omega, state.pitch.sigma, state.yaw.omega,
                            state.yaw.sigma)).reshape(2, 2, 3)
    return Discretization(
        phi=step[0, :, :NS], step=step, omega=modal[:, 0],
        sigma=modal[:, 1], modal=modal, steps=tuple(step[i] for i in range(substeps)),
        sigma_list=tuple(modal[:, 1].ravel().tolist()),
    )
