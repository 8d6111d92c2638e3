r"""Linearized loops of one plane at frozen flight time, exact in discrete time.

The offline loop is a sampled-data system at dt = 1/fs: the controller's command u[k] is
held over [k dt, (k+1) dt) and reaches the servo tau later.  The plane's 11 continuous
states (:func:`flv_ros.core.plant.plane_matrices`) are discretized exactly (zero-order
hold); the delay tau = n dt + tau_f is a shift register of past commands::

    x[k+1] = Phi x[k] + Gamma_old u[k-n-1] + Gamma_new u[k-n]
    y[k]   = (q_T, theta_T) = (q - sum_j sigma_j g_j',  theta - sum_j sigma_j g_j)

``rigid=True`` removes the bending (K_j f_j = sigma_j = 0): the rigid loop of the margins.
The controller is the discrete state space of the selected vibration-control mode with
the autopilot gains, u = K(z) y (:func:`controller_ss`), linearized at frozen frequency
estimates: the notches' centres and the proposed components' omega_hat are parameters.
The loop is broken at the actuator input, L(z) = -K(z) P(z), closed-loop stability is
the spectral radius of the closed-loop matrix.  All of it uses only numpy/scipy;
:mod:`flv_ros.core.analysis` computes the margins and the L1 norm from these.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from flv_ros.core.autopilot import AutopilotGains, design_gains
from flv_ros.core.notch import ADAPTIVE_NOTCH, FIXED_NOTCH, NotchDesign, notch_coefficients
from flv_ros.core.plant import NX, plane_matrices, zoh_integral
from flv_ros.core.scenario import DEFAULT_RATE_HZ
from flv_ros.core.vehicle import DEFAULT_CROSSOVER_RAD_S, PlaneModel, Servo, Vehicle
from flv_ros.core.vibration import (
    DEFAULT_DESIGN,
    ModelArrays,
    ProposedDesign,
    butter_highpass2,
    crossover_correction,
    fixed_frame_realization_stages,
    gain_stages,
    plane_gains_v,
)

LINEAR_MODES = ("none", "notch", "adaptive-notch", "proposed", "oracle", "classical",
                "robust")


@dataclass(frozen=True)
class StateSpace:
    """Discrete state space x[k+1] = A x + B u, y = C x + D u (sample time ``dt``)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def freqresp(self, omega: np.ndarray) -> np.ndarray:
        """Response at z = e^{j omega dt}, shape (n_omega, n_out, n_in)."""
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        n = self.n_states
        out = np.empty((omega.size, self.C.shape[0], self.B.shape[1]), dtype=complex)
        eye = np.eye(n)
        for i, w in enumerate(omega):
            z = np.exp(1j * w * self.dt)
            if n:
                out[i] = self.C @ np.linalg.solve(z * eye - self.A, self.B) + self.D
            else:
                out[i] = self.D
        return out


def series(first: StateSpace, second: StateSpace) -> StateSpace:
    """second ∘ first (the output of ``first`` feeds ``second``)."""
    n1, n2 = first.n_states, second.n_states
    A = np.zeros((n1 + n2, n1 + n2))
    A[:n1, :n1] = first.A
    A[n1:, :n1] = second.B @ first.C
    A[n1:, n1:] = second.A
    B = np.vstack([first.B, second.B @ first.D])
    C = np.hstack([second.D @ first.C, second.C])
    return StateSpace(A, B, C, second.D @ first.D, first.dt)


def parallel(a: StateSpace, b: StateSpace) -> StateSpace:
    """a + b (same input, outputs added)."""
    n1, n2 = a.n_states, b.n_states
    A = np.zeros((n1 + n2, n1 + n2))
    A[:n1, :n1] = a.A
    A[n1:, n1:] = b.A
    return StateSpace(A, np.vstack([a.B, b.B]), np.hstack([a.C, b.C]), a.D + b.D, a.dt)


def gain(k: np.ndarray | float, dt: float, n_in: int = 1) -> StateSpace:
    D = np.atleast_2d(np.asarray(k, dtype=float))
    return StateSpace(np.zeros((0, 0)), np.zeros((0, n_in)), np.zeros((D.shape[0], 0)), D, dt)


def biquad_ss(coef: Sequence[float], dt: float) -> StateSpace:
    """Direct form II transposed biquad (b0, b1, b2, a1, a2) as a state space."""
    b0, b1, b2, a1, a2 = coef
    return StateSpace(
        np.array([[-a1, 1.0], [-a2, 0.0]]),
        np.array([[b1 - a1 * b0], [b2 - a2 * b0]]),
        np.array([[1.0, 0.0]]),
        np.array([[b0]]),
        dt,
    )


def select(index: int, n: int, dt: float) -> StateSpace:
    """Pick input ``index`` of ``n``."""
    D = np.zeros((1, n))
    D[0, index] = 1.0
    return gain(D, dt, n)


def plant_ss(model: PlaneModel, servo: Servo, dt: float, *, rigid: bool = False) -> StateSpace:
    """u -> (q_T, theta_T) with the delay line (module docstring)."""
    if rigid:
        model = replace(model, kf=np.zeros(3), sigma=np.zeros(3))
    Ac, b_u, _ = plane_matrices(model, servo)
    ticks = servo.delay_s / dt
    n = int(np.floor(ticks + 1e-9))
    frac = (ticks - n) * dt
    frac = frac if frac > 1e-12 else 0.0
    if frac == 0.0:
        phi, g_new = zoh_integral(Ac, b_u[:, None], dt)
        g_old = np.zeros_like(g_new)
    else:
        ph_after, g_new = zoh_integral(Ac, b_u[:, None], dt - frac)
        _, g_before = zoh_integral(Ac, b_u[:, None], frac)
        g_old = ph_after @ g_before
        phi, _ = zoh_integral(Ac, b_u[:, None], dt)
    nd = n + 1  # delay states u[k-1] ... u[k-n-1]
    N = NX + nd
    A = np.zeros((N, N))
    B = np.zeros((N, 1))
    A[:NX, :NX] = phi

    def add_input(lag: int, g: np.ndarray) -> None:  # u[k - lag]
        if lag == 0:
            B[:NX] += g
        else:
            A[:NX, NX + lag - 1:NX + lag] += g

    add_input(n, g_new)
    add_input(n + 1, g_old)
    B[NX, 0] = 1.0
    for i in range(1, nd):
        A[NX + i, NX + i - 1] = 1.0
    C = np.zeros((2, N))
    C[0, 1] = 1.0
    C[0, 6:9] = -model.sigma
    C[1, 2] = 1.0
    C[1, 3:6] = -model.sigma
    return StateSpace(A, B, C, np.zeros((2, 1)), dt)


def proposed_component_ss(
    model: PlaneModel, servo: Servo, gains: AutopilotGains, omega_hat: Sequence[float],
    dt: float, design: ProposedDesign = DEFAULT_DESIGN, *, modes: Sequence[int] = (0, 1, 2),
    omega_c: float = DEFAULT_CROSSOVER_RAD_S, omega_gains: Sequence[float] | None = None,
) -> StateSpace:
    """q_T -> sum_j u_j of the proposed control at frozen omega_hat (all fades = 1), the
    joint gains of the active set ``modes`` (:func:`flv_ros.core.vibration.plane_gains_v`).

    ``omega_gains``: the frequencies the gains c_j and the low-pass coefficients a_j were
    solved at (default ``omega_hat``); the controller re-solves them only when omega_hat
    moved by more than ``design.resolve_tol``, while the demodulation always rotates at
    omega_hat (:func:`flv_ros.core.vibration.proposed_tick`)."""
    hp = biquad_ss(butter_highpass2(design.highpass_rad_s, dt), dt)
    total: StateSpace | None = None
    w_all = np.asarray(omega_hat, dtype=float)
    w_g = w_all if omega_gains is None else np.asarray(omega_gains, dtype=float)
    active = np.zeros(3, dtype=bool)
    active[list(modes)] = True
    c_all, a_all, _ = plane_gains_v(ModelArrays.one(model, gains), servo, w_g, active, dt,
                                    design, omega_c)
    stages = gain_stages(design)
    for j in modes:
        w = float(w_all[j])
        ss = StateSpace(*fixed_frame_realization_stages(
            [complex(v) for v in c_all[j]], stages, w, float(a_all[j]), design.lp_order, dt), dt)
        total = ss if total is None else parallel(total, ss)
    return series(hp, total)


def notch_cascade_ss(centres: Sequence[float], design: NotchDesign, dt: float) -> StateSpace:
    out: StateSpace | None = None
    for w in centres:
        b = biquad_ss(notch_coefficients(float(w), design.zeta_z, design.zeta_p, dt), dt)
        out = b if out is None else series(out, b)
    return out


def controller_ss(
    mode: str, model: PlaneModel, servo: Servo, gains: AutopilotGains, dt: float, *,
    omega_hat: Sequence[float] | None = None, design: ProposedDesign = DEFAULT_DESIGN,
    omega_c: float = DEFAULT_CROSSOVER_RAD_S, omega_gains: Sequence[float] | None = None,
    fixed: StateSpace | None = None,
) -> StateSpace:
    """(q_T, theta_T) -> u of a vibration-control mode (``fixed``: the controller of the
    ``classical`` or ``robust`` design at this point, :func:`frozen_loop` builds it);
    ``omega_hat`` default: the model's;
    ``omega_c``: the design crossover of the proposed mode's gain correction;
    ``omega_gains`` (proposed only): where the joint gains, the low-pass coefficients and
    the crossover leak were solved (default ``omega_hat``, see
    :func:`proposed_component_ss`)."""
    w = model.omega if omega_hat is None else np.asarray(omega_hat, dtype=float)
    rigid_law = gain([[-gains.k_q, -gains.k_theta]], dt, 2)
    if mode == "none":
        return rigid_law
    if mode in ("classical", "robust"):
        if fixed is None:
            raise ValueError(f"mode {mode!r} needs its synthesised controller (fixed=)")
        return fixed
    if mode in ("notch", "adaptive-notch"):
        nd = FIXED_NOTCH if mode == "notch" else ADAPTIVE_NOTCH
        centres = model.omega if mode == "notch" else w
        q = series(series(select(0, 2, dt), notch_cascade_ss(centres, nd, dt)),
                   gain(-gains.k_q, dt))
        th = series(series(select(1, 2, dt), notch_cascade_ss(centres, nd, dt)),
                    gain(-gains.k_theta, dt))
        return parallel(q, th)
    if mode in ("proposed", "oracle"):  # oracle: proposed at the true frequencies
        comp_q = proposed_component_ss(model, servo, gains, w, dt, design, omega_c=omega_c,
                                       omega_gains=omega_gains)
        if omega_gains is None:
            leak = complex(comp_q.freqresp(np.array([omega_c]))[0, 0, 0])
        else:  # the controller's cached leak, solved with the gains (proposed_tick)
            _, _, leaks = plane_gains_v(ModelArrays.one(model, gains), servo,
                                        np.asarray(omega_gains, dtype=float),
                                        np.ones(3, dtype=bool), dt, design, omega_c)
            leak = complex(np.sum(leaks))
        dk_theta, dk_q = crossover_correction(leak, omega_c)
        law = gain([[-(gains.k_q + dk_q), -(gains.k_theta + dk_theta)]], dt, 2)
        return parallel(law, series(select(0, 2, dt), comp_q))
    raise ValueError(f"unknown mode {mode!r}")


def loop_at_input(plant: StateSpace, ctrl: StateSpace) -> StateSpace:
    """L(z) = -K(z) P(z): the loop broken at the actuator input (negative feedback form)."""
    ol = series(plant, ctrl)
    return StateSpace(ol.A, ol.B, -ol.C, -ol.D, ol.dt)


def closed_loop(
    plant: StateSpace, ctrl: StateSpace, *, extra_out: StateSpace | None = None,
    n_inject: int = 1,
) -> StateSpace:
    """Closed loop u = K y + v; inputs v (n_inject, all added at u), outputs y, or
    ``extra_out`` driven by q_T (its states appended, not fed back)."""
    dt = plant.dt
    np_, nc = plant.n_states, ctrl.n_states
    if np.any(plant.D):
        raise ValueError("plant must be strictly proper")
    # u = Cc xc + Dc C xp + v
    Cp = plant.C
    A = np.zeros((np_ + nc, np_ + nc))
    A[:np_, :np_] = plant.A + plant.B @ ctrl.D @ Cp
    A[:np_, np_:] = plant.B @ ctrl.C
    A[np_:, :np_] = ctrl.B @ Cp
    A[np_:, np_:] = ctrl.A
    B = np.zeros((np_ + nc, n_inject))
    B[:np_] = np.repeat(plant.B, n_inject, axis=1)
    C = np.hstack([Cp, np.zeros((Cp.shape[0], nc))])
    cl = StateSpace(A, B, C, np.zeros((C.shape[0], n_inject)), dt)
    if extra_out is None:
        return cl
    qsel = StateSpace(cl.A, cl.B, cl.C[0:1], cl.D[0:1], dt)
    return series(qsel, extra_out)


@dataclass(frozen=True)
class FrozenLoop:
    """Plant, gains and controller of one plane at one flight time and mode."""

    t: float
    mode: str
    model: PlaneModel
    servo: Servo
    gains: AutopilotGains
    dt: float
    plant: StateSpace
    rigid_plant: StateSpace
    ctrl: StateSpace
    # design crossover of the proposed mode's gain correction
    omega_c: float = DEFAULT_CROSSOVER_RAD_S

    def loop(self, *, rigid: bool = True) -> StateSpace:
        return loop_at_input(self.rigid_plant if rigid else self.plant, self.ctrl)

    def closed(self) -> StateSpace:
        return closed_loop(self.plant, self.ctrl)


def fixed_design_ss(mode: str, vehicle: Vehicle, t: float, plane: str, rate_hz: float
                    ) -> StateSpace | None:
    """The synthesised controller of ``classical`` / ``robust`` at flight time ``t``."""
    if mode == "classical":
        from flv_ros.core.designs.classical import classical_controller_ss, classical_design
        st = vehicle.at(t)
        return classical_controller_ss(
            st.plane(plane), st.servo, classical_design(vehicle, rate_hz=rate_hz),
            1.0 / rate_hz, crossover_rad_s=vehicle.crossover_rad_s,
            phase_margin_deg=vehicle.phase_margin_deg)
    if mode == "robust":
        from flv_ros.core.designs.robust import robust_controller_ss
        return robust_controller_ss(vehicle, t, plane=plane, rate_hz=rate_hz)
    return None


def frozen_loop(
    vehicle: Vehicle, t: float, mode: str, *, plane: str = "pitch",
    rate_hz: float = DEFAULT_RATE_HZ,
    omega_hat: Sequence[float] | None = None, design: ProposedDesign = DEFAULT_DESIGN,
) -> FrozenLoop:
    """The linearized loop of ``plane`` at flight time ``t`` for ``mode``."""
    dt = 1.0 / rate_hz
    state = vehicle.at(t)
    model = state.plane(plane)
    gains = design_gains(model, state.servo, crossover_rad_s=vehicle.crossover_rad_s,
                         phase_margin_deg=vehicle.phase_margin_deg)
    return FrozenLoop(
        t=float(t), mode=mode, model=model, servo=state.servo, gains=gains, dt=dt,
        plant=plant_ss(model, state.servo, dt),
        rigid_plant=plant_ss(model, state.servo, dt, rigid=True),
        ctrl=controller_ss(mode, model, state.servo, gains, dt, omega_hat=omega_hat,
                           design=design, omega_c=vehicle.crossover_rad_s,
                           fixed=fixed_design_ss(mode, vehicle, t, plane, rate_hz)),
        omega_c=float(vehicle.crossover_rad_s),
    )
