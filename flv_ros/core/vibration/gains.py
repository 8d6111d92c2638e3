r"""Gains of the proposed vibration control: the joint solve and its cache.

Component j is u_j = Re{2 e^{j phi_j} c_j y_j,n}, so at a frequency w it answers
(:mod:`flv_ros.core.vibration.design`)::

    T_j(w) = HP(z) [c_j LP_j(z e^{-j w_j dt}) + conj(c_j) LP_j(z e^{+j w_j dt})],  z = e^{j w dt}

The desired vibration feedback (q_T -> u, on top of the rigid law) at a mode's frequency
cancels the autopilot's reaction and injects the target damping::

    D(w) = F_eff / (1 + F_eff G_r) + C/s,   F_eff = 2 w (zeta_t - zeta) / (sigma K f H)

The components of all active modes are solved jointly so that their sum meets D(w_k) at
every active estimate w_k::

    sum_j T_j(w_k) = D(w_k)

a real-linear system M x = b of size 2 |A| (inactive rows/columns: identity, c = 0).

Two estimates close together (ridge on the joint solve).  When two estimates are closer
than the sub-band bandwidth, the two components' responses are nearly collinear and the
exact solve asks for large, opposite gains (in closed loop: cycling on the servo limits).
The system is therefore solved with a ridge on its column-normalized form::

    x = argmin |M x - b|^2 + r^2 sum_i |M_:i|^2 x_i^2 = (M^T M + r^2 diag(M^T M))^{-1} M^T b

with r = ``gain_ridge``: components well apart move by ~r^2 relative, near-collinear ones
are held to moderate gains.  The ridge is part of the gains, so the linearized loop
(:func:`flv_ros.core.linear_loop.proposed_component_ss`) contains it.

Everything is vectorized over leading axes (..., 3): one plane, or a batch of planes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from flv_ros.core.autopilot import AutopilotGains
from flv_ros.core.filters import biquad_response, butter_highpass2, servo_response
from flv_ros.core.vehicle import PlaneModel, Servo
from flv_ros.core.vibration.design import ProposedDesign


@dataclass(frozen=True)
class ModelArrays:
    """The model data the gains need, as arrays broadcastable against omega (..., 3)."""

    sigma: np.ndarray  # (..., 3)
    kf: np.ndarray  # (..., 3)
    zeta: np.ndarray  # (..., 3)
    tf: np.ndarray  # (..., 1, 4): a1, a2, a3, a4
    k_q: np.ndarray  # (..., 1)
    k_theta: np.ndarray  # (..., 1)

    @staticmethod
    def of(models: Sequence[PlaneModel], gains: Sequence[AutopilotGains]) -> ModelArrays:
        """Stack of planes (P, 3) from sequences of models and gains."""
        return ModelArrays(
            sigma=np.array([m.sigma for m in models], dtype=float),
            kf=np.array([m.kf for m in models], dtype=float),
            zeta=np.array([m.zeta for m in models], dtype=float),
            tf=np.array([m.tf_coefficients for m in models], dtype=float)[:, None, :],
            k_q=np.array([g.k_q for g in gains], dtype=float)[:, None],
            k_theta=np.array([g.k_theta for g in gains], dtype=float)[:, None],
        )

    @staticmethod
    def one(model: PlaneModel, gains: AutopilotGains) -> ModelArrays:
        """One plane (3,) from its model and gains."""
        m = ModelArrays.of([model], [gains])
        return ModelArrays(m.sigma[0], m.kf[0], m.zeta[0], m.tf[0], m.k_q[0], m.k_theta[0])


def rigid_reaction_v(ma: ModelArrays, servo: Servo, omega: np.ndarray, dt: float
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(residue sigma K f H, G_r = H (a1 s + a2)/(s^2 + a3 s + a4), C/s) at omega."""
    s = 1j * omega
    h = servo_response(servo, omega, dt)
    a1, a2, a3, a4 = (ma.tf[..., i] for i in range(4))
    g_r = h * (a1 * s + a2) / (s * s + a3 * s + a4)
    return ma.sigma * ma.kf * h, g_r, ma.k_q + ma.k_theta / s


def autopilot_damping_v(ma: ModelArrays, servo: Servo, omega: np.ndarray, dt: float
                        ) -> np.ndarray:
    """First-order modal damping with the rigid autopilot alone (mode ``none``)::

        zeta_0 = zeta + Re{sigma K f H F0_eff} / (2 omega),  F0 = -C/s,
        F0_eff = F0 / (1 - F0 G_r)
    """
    residue, g_r, c_over_s = rigid_reaction_v(ma, servo, omega, dt)
    f0 = -c_over_s
    return ma.zeta + (residue * f0 / (1.0 - f0 * g_r)).real / (2.0 * omega)


def target_zeta_v(ma: ModelArrays, servo: Servo, omega: np.ndarray, dt: float,
                  design: ProposedDesign) -> np.ndarray:
    """Scheduled target damping per mode (:mod:`flv_ros.core.vibration.design`)::

        zeta_t = target_zeta - kappa max(zeta_0, 0)     (kappa = ``zeta_credit``)

    zeta_0 the autopilot-only damping (:func:`autopilot_damping_v`) at ``omega``.
    """
    floor = np.asarray(design.target_zeta, dtype=float)
    if design.zeta_credit <= 0.0:
        return np.broadcast_to(floor, np.shape(omega)).copy()
    z0 = autopilot_damping_v(ma, servo, omega, dt)
    return floor - design.zeta_credit * np.maximum(z0, 0.0)


def desired_feedback_v(ma: ModelArrays, servo: Servo, omega: np.ndarray, dt: float,
                       design: ProposedDesign) -> np.ndarray:
    """D(omega): the vibration feedback that cancels the autopilot's reaction and injects
    the target damping of a mode at ``omega`` (module docstring)."""
    residue, g_r, c_over_s = rigid_reaction_v(ma, servo, omega, dt)
    zt = target_zeta_v(ma, servo, omega, dt, design)
    f_eff = 2.0 * omega * (zt - ma.zeta) / residue
    return f_eff / (1.0 + f_eff * g_r) + c_over_s


def gain_stages(design: ProposedDesign) -> tuple[int, ...]:
    """The (1-based) low-pass stages whose outputs carry a gain: the last one, (n,)."""
    return (design.lp_order,)


def plane_gains_v(
    ma: ModelArrays, servo: Servo, omega: np.ndarray, active: np.ndarray, dt: float,
    design: ProposedDesign, omega_c: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint complex gains of the active components (module docstring).

    Parameters
    ----------
    ma : ModelArrays
        Model data broadcastable against ``omega``.
    servo : Servo
        Actuator (with delay) of the plant.
    omega : ndarray (..., 3)
        Frequencies the components demodulate at, rad/s.
    active : ndarray of bool (..., 3)
        Components that are on (the others get c = 0).
    dt : float
        Control period, s.
    design : ProposedDesign
        Tuning (beta, n, high-pass corner, ridge).
    omega_c : float
        Design crossover of the rigid loop, rad/s.

    Returns
    -------
    c : ndarray complex (..., 3, 1)
        Gain of each component on the output of its last low-pass stage.
    a : ndarray (..., 3)
        One-pole coefficients a_j = 1 - exp(-beta_j omega_j dt).
    leak : ndarray complex (..., 3)
        Each component's response at the design crossover omega_c.
    """
    omega = np.asarray(omega, dtype=float)
    active = np.asarray(active, dtype=bool)
    stages = gain_stages(design)
    S = len(stages)
    beta = np.asarray(design.bandwidth_ratio, dtype=float)
    a = 1.0 - np.exp(-beta * omega * dt)
    hpc = butter_highpass2(design.highpass_rad_s, dt)
    rot = np.exp(1j * omega * dt)  # demodulation rotation of component j
    aj = a[..., None, :]
    rj = rot[..., None, :]
    # plus / minus images [..., k, j, s] at the frequencies omega (..., 3) indexed by k
    z = np.exp(1j * omega * dt)[..., :, None]
    hp = biquad_response(hpc, z)
    lp_p = a[..., None, :] / (1.0 - (1.0 - aj) * rj / z)
    lp_m = a[..., None, :] / (1.0 - (1.0 - aj) / (rj * z))
    p0 = np.stack([hp * lp_p ** s for s in stages], axis=-1)
    m0 = np.stack([hp * lp_m ** s for s in stages], axis=-1)
    rhs = desired_feedback_v(ma, servo, omega, dt, design)
    shape = omega.shape[:-1]
    nu = 2 * 3 * S
    A = np.zeros(shape + (nu, nu))
    b = np.zeros(shape + (nu,))
    # row index (k, re/im) -> 2 k + r; column (j, s, re/im) -> 2 (S j + s) + r
    p = p0.reshape(shape + (3, 3 * S))  # [k, (j, s)]
    m = m0.reshape(shape + (3, 3 * S))
    sp, sm = p + m, p - m
    A[..., 0::2 * S, 0::2] = sp.real
    A[..., 0::2 * S, 1::2] = -sm.imag
    A[..., 1::2 * S, 0::2] = sp.imag
    A[..., 1::2 * S, 1::2] = sm.real
    b[..., 0::2 * S] = rhs.real
    b[..., 1::2 * S] = rhs.imag
    act = np.repeat(active, 2 * S, axis=-1)  # (..., nu)
    keep = act[..., :, None] & act[..., None, :]
    eye = np.broadcast_to(np.eye(nu), A.shape)
    A = np.where(keep, A, np.where(act[..., :, None], 0.0, eye))
    b = np.where(act, b, 0.0)
    if design.gain_ridge > 0.0:
        # ridge on the column-normalized system: min |A x - b|^2 + r^2 sum_i |A_:i|^2 x_i^2
        At = np.swapaxes(A, -1, -2)
        N = At @ A
        diag = np.diagonal(N, axis1=-2, axis2=-1)
        N = N + design.gain_ridge**2 * diag[..., None, :] * np.eye(nu)
        x = np.linalg.solve(N, (At @ b[..., None]))[..., 0]
    else:
        x = np.linalg.solve(A, b[..., None])[..., 0]
    c = (x[..., 0::2] + 1j * x[..., 1::2]).reshape(shape + (3, S))
    zc = complex(math.cos(omega_c * dt), math.sin(omega_c * dt))
    lpc_p = a / (1.0 - (1.0 - a) * rot / zc)
    lpc_m = a / (1.0 - (1.0 - a) / (rot * zc))
    leak = biquad_response(hpc, zc) * sum(
        c[..., i] * lpc_p ** s + c[..., i].conj() * lpc_m ** s for i, s in enumerate(stages))
    return c, a, leak


def crossover_correction(leak: complex, omega_c: float) -> tuple[float, float]:
    """(dK_theta, dK_q) that keep L(j omega_c) of the rigid design: dK_q + dK_theta/(j w_c)
    = T(j w_c), i.e. dK_q = Re T, dK_theta = -w_c Im T (:mod:`~flv_ros.core.vibration.design`)."""
    return -omega_c * leak.imag, leak.real


@dataclass
class GainCache:
    """The last joint solve of each plane: the frequencies and active set it was made for."""

    omega: np.ndarray
    acquired: np.ndarray
    c: np.ndarray
    a: np.ndarray
    leak: np.ndarray


def cached_gains(cache: GainCache | None, ma: ModelArrays, servo: Servo, omega: np.ndarray,
                 acquired: np.ndarray, dt: float, design: ProposedDesign, omega_c: float
                 ) -> tuple[GainCache, np.ndarray, np.ndarray, np.ndarray]:
    """Joint gains, re-solved only for the planes (rows) whose active set changed or one of
    whose frequencies moved by more than ``resolve_tol`` (relative) since their last solve
    (``cache`` None after a model update forces every row).  The demodulation uses the
    exact omega; the gains are those of omega_g, |omega/omega_g - 1| <= resolve_tol.

    Returns
    -------
    (cache, c, a, leak)
        The updated cache and the gains of :func:`plane_gains_v`.
    """
    if cache is None:
        c, a, leak = plane_gains_v(ma, servo, omega, acquired, dt, design, omega_c)
        return GainCache(omega.copy(), acquired.copy(), c, a, leak), c, a, leak
    og, ag = cache.omega, cache.acquired
    moved = ((acquired != ag) | (np.abs(omega - og) > design.resolve_tol * og)).any(axis=-1)
    if not moved.any():
        return cache, cache.c, cache.a, cache.leak
    if omega.ndim == 1:
        c, a, leak = plane_gains_v(ma, servo, omega, acquired, dt, design, omega_c)
        return GainCache(omega.copy(), acquired.copy(), c, a, leak), c, a, leak
    idx = np.nonzero(moved)
    lead = omega.shape[:-1]
    sub = ModelArrays(*(_rows(f, lead, idx)
                        for f in (ma.sigma, ma.kf, ma.zeta, ma.tf, ma.k_q, ma.k_theta)))
    cs, as_, ls = plane_gains_v(sub, servo, omega[idx], acquired[idx], dt, design, omega_c)
    new = GainCache(og.copy(), ag.copy(), cache.c.copy(), cache.a.copy(), cache.leak.copy())
    new.omega[idx], new.acquired[idx] = omega[idx], acquired[idx]
    new.c[idx], new.a[idx], new.leak[idx] = cs, as_, ls
    return new, new.c, new.a, new.leak


def _rows(f: np.ndarray, lead: tuple, idx: tuple) -> np.ndarray:
    """Rows ``idx`` of a per-plane model field broadcast to the lead shape (..., planes)."""
    trail = f.shape[1:] if f.ndim >= 2 else ()
    return np.broadcast_to(f, lead + trail)[idx]


__all__ = ["GainCache", "ModelArrays", "autopilot_damping_v", "cached_gains",
           "crossover_correction", "desired_feedback_v", "gain_stages", "plane_gains_v",
           "rigid_reaction_v", "target_zeta_v"]
