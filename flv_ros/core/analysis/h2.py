r"""Buffet response (H2) of a frozen loop, defined independently of the sample rate.

The buffet is a modal force d_j (m/s^2 per unit generalized mass, the plant's exogenous
modal input, :func:`flv_ros.core.plant.plane_matrices`) of continuous-time white noise with
two-sided intensity W = diag(W_j) (:meth:`flv_ros.core.requirements.Requirements.
buffet_intensity`, scaled by the dynamic pressure).  Over one sample the plant state gains
a zero-mean increment of covariance (Van Loan)::

    Q_d = int_0^dt e^{A s} E W E^T e^{A^T s} ds,
    expm([[-A, E W E^T], [0, A^T]] dt) = [[., F12], [0, F22]],  Q_d = F22^T F12,

exact for the sampled-data loop (the controller holds its command between samples), so
the stationary covariance at the sample instants is the solution of the discrete
Lyapunov equation P = A_cl P A_cl^T + B_w Q_d B_w^T (B_w: the plant's rows of the closed
loop) and does not depend on dt beyond the loop's own sampled-data effect.  The figures
are RMS values at the sample instants::

    h2_q_T = sqrt(c_q P c_q^T) (rad/s),  h2_delta (rad),  h2_delta_rate (rad/s)

(the H2 norm of the closed loop from the normalised buffet times its intensity).

Open-loop reference (issue 13 item 2): the structure's response to the same buffet with
the bending not fed back, the rigid loop closed on q_r: the controller is fed by the
plant with sigma = 0 in its measurement, the score q_T still uses the true sigma.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.linalg import expm, solve_discrete_lyapunov

from flv_ros.core.linear_loop import FrozenLoop, StateSpace, closed_loop, plant_ss
from flv_ros.core.plant import I_DELTA, I_DRATE, I_GDOT, NX, plane_matrices


@dataclass(frozen=True)
class BuffetResponse:
    """RMS responses to the buffet at the sample instants."""

    q_T: float  # rad/s
    delta: float  # rad
    delta_rate: float  # rad/s


def buffet_covariance(fl: FrozenLoop, intensity: np.ndarray) -> np.ndarray:
    """Q_d (NX x NX) of the plant states over one sample (module docstring)."""
    A, _, E = plane_matrices(fl.model, fl.servo)
    Ew = E[:, 1:4]  # the three modal forces
    W = np.diag(np.asarray(intensity, dtype=float))
    n = NX
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = Ew @ W @ Ew.T
    M[n:, n:] = A.T
    F = expm(M * fl.dt)
    Qd = F[n:, n:].T @ F[:n, n:]
    return 0.5 * (Qd + Qd.T)


def buffet_loop(fl: FrozenLoop, intensity: np.ndarray, *, open_loop_reference: bool = False
                ) -> StateSpace:
    """Closed loop from unit-variance discrete noise w (NX) to (q_T, delta, delta').

    B_w = [L; 0] with L L^T = Q_d, so that its H2 norms (row by row) are the RMS
    responses.  ``open_loop_reference``: the controller sees the plant without the
    bending in the measurement (module docstring)."""
    Qd = buffet_covariance(fl, intensity)
    lam, vec = np.linalg.eigh(Qd)
    Lq = vec * np.sqrt(np.clip(lam, 0.0, None))
    fb = fl.plant
    if open_loop_reference:
        fb = plant_ss(replace(fl.model, sigma=np.zeros(3)), fl.servo, fl.dt)
    cl = closed_loop(fb, fl.ctrl)
    nt = cl.n_states
    B = np.zeros((nt, NX))
    B[:NX] = Lq
    C = np.zeros((3, nt))
    C[0, :fl.plant.n_states] = fl.plant.C[0]  # true q_T (true sigma)
    C[1, I_DELTA] = 1.0
    C[2, I_DRATE] = 1.0
    return StateSpace(cl.A, B, C, np.zeros((3, NX)), fl.dt)


def buffet_response(fl: FrozenLoop, intensity: np.ndarray, *,
                    open_loop_reference: bool = False) -> BuffetResponse:
    """RMS of q_T, delta and delta' under the buffet (NaN: the loop is unstable)."""
    sys = buffet_loop(fl, intensity, open_loop_reference=open_loop_reference)
    if np.max(np.abs(np.linalg.eigvals(sys.A))) >= 1.0:
        return BuffetResponse(float("nan"), float("nan"), float("nan"))
    P = solve_discrete_lyapunov(sys.A, sys.B @ sys.B.T)
    var = np.einsum("ij,jk,ik->i", sys.C, P, sys.C)
    r = np.sqrt(np.clip(var, 0.0, None))
    return BuffetResponse(float(r[0]), float(r[1]), float(r[2]))


def modal_rate_rms(fl: FrozenLoop, intensity: np.ndarray) -> np.ndarray:
    """RMS of each g_j' under the buffet (closed loop), shape (3,)."""
    sys = buffet_loop(fl, intensity)
    P = solve_discrete_lyapunov(sys.A, sys.B @ sys.B.T)
    return np.sqrt(np.diag(P)[I_GDOT])
