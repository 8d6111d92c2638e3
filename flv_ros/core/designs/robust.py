r"""``robust``: H-infinity loop-shaping controller per flight point, scheduled over flight time.

Shaped plant (McFarlane-Glover loop shaping, the classical design as the shaping weight).
With the classical filter F and its re-solved rigid gains (K_theta, K_q)
(:mod:`.classical`), the SISO shaped plant from the actuator command u to
y_s = -F (K_q q_T + K_theta theta_T) is, in continuous time::

    G_s(s) = -F(s) [K_q, K_theta] G(s) D(s)

G the plane's 11-state model with the three bending modes (:func:`flv_ros.core.plant.
plane_matrices`, the INS outputs q_T, theta_T with the mode slopes sigma), D a Pade
approximant (order :data:`PADE_ORDER`) of the transport delay plus the half-sample delay of
the zero-order hold.  The theta integrator is made leaky (-:data:`LEAK` 1/s) for the
synthesis only (the Riccati equations need no pole on the imaginary axis).  K_inf = 1 is
the classical design (u = y_s).

Synthesis (robust stabilisation of normalised coprime-factor uncertainty, which covers the
bending modes' frequency/gain uncertainty as a perturbation of G_s).  Generalised plant
y = G_s (u + w_1) + w_2, z = (y, u), measurement y, controller u = K_inf y::

    T_zw = [I; K_inf] (I - G_s K_inf)^-1 [G_s, I],    min ||T_zw||_inf = gamma_opt

gamma_opt from ``control.hinfsyn`` (slycot sb10ad).  Its controller at gamma_opt is
numerically ill-conditioned on this plant (the returned closed loop is unstable), so the
controller is the suboptimal one at gamma = :data:`GAMMA_FACTOR` gamma_opt from slycot
``sb10fd`` (the routine python-control's synthesis wraps); its stability margin for
coprime-factor perturbations is 1/gamma.  The loop controller is u = K_inf F applied to
(K_theta (theta_c - theta_T) - K_q q_T), K_inf discretised by Tustin.

Scheduling: one K_inf per flight-time point t_i of the vehicle table (cached per vehicle
content hash); between t_i and t_{i+1} the command is the blend
(1 - lambda) u_i + lambda u_{i+1}, lambda = (t - t_i) / (t_{i+1} - t_i), both controllers
running on the same input (:class:`BlendedController`), so no state is ever transferred
between different realisations.  At a table point the linear loop is exactly K_inf,i.
"""

from __future__ import annotations

import bisect
import warnings
from collections.abc import Callable
from typing import TypeVar

import control as ct
import numpy as np
import slycot
from scipy.linalg import matrix_balance

from flv_ros.core.designs.cache import cached
from flv_ros.core.designs.classical import (
    ClassicalDesign,
    StreamingFilter,
    classical_design,
    resolved_gains,
)
from flv_ros.core.linear_loop import StateSpace, gain, parallel, select, series
from flv_ros.core.plant import I_THETA, plane_matrices
from flv_ros.core.scenario import DEFAULT_RATE_HZ
from flv_ros.core.vehicle import PlaneModel, Servo, Vehicle

T = TypeVar("T")

VERSION = 1
PADE_ORDER = 3
LEAK = 1e-3  # 1/s, theta integrator leak of the synthesis model
GAMMA_FACTOR = 1.2


def shaped_plant(model: PlaneModel, servo: Servo, design: ClassicalDesign, *,
                 crossover_rad_s: float, phase_margin_deg: float, dt: float) -> ct.StateSpace:
    """G_s (module docstring), balanced by a diagonal similarity."""
    g = resolved_gains(model, servo, design, crossover_rad_s=crossover_rad_s,
                       phase_margin_deg=phase_margin_deg)
    A, b, _ = plane_matrices(model, servo)
    A = A.copy()
    A[I_THETA, I_THETA] = -LEAK
    C = np.zeros((2, A.shape[0]))
    C[0, 1] = 1.0
    C[0, 6:9] = -model.sigma
    C[1, I_THETA] = 1.0
    C[1, 3:6] = -model.sigma
    G = ct.ss(A, b[:, None], C, np.zeros((2, 1)))
    delay = ct.ss(ct.tf(*ct.pade(servo.delay_s + 0.5 * dt, PADE_ORDER)))
    gs = ct.ss(-(ct.ss(ct.tf(*design.tf())) * (ct.ss([], [], [], [[g.k_q, g.k_theta]]) * G))
               * delay)
    Ab, T = matrix_balance(gs.A, permute=False, separate=False)
    Ti = np.linalg.inv(T)
    return ct.ss(Ab, Ti @ gs.B, gs.C @ T, gs.D)


def generalized_plant(gs: ct.StateSpace) -> ct.StateSpace:
    """P: (w_1, w_2, u) -> (z_1 = y, z_2 = u, y) with y = G_s (u + w_1) + w_2."""
    n = gs.nstates
    Bp, Cp = np.asarray(gs.B), np.asarray(gs.C)
    return ct.ss(gs.A, np.hstack([Bp, np.zeros((n, 1)), Bp]),
                 np.vstack([Cp, np.zeros((1, n)), Cp]),
                 np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]))


def hinf_controller(gs: ct.StateSpace) -> tuple[ct.StateSpace, float, float]:
    """(K_inf, gamma, gamma_opt) of the shaped plant (module docstring), continuous."""
    P = generalized_plant(gs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, _, gamma_opt, _ = ct.hinfsyn(P, 1, 1)
    gamma = GAMMA_FACTOR * float(gamma_opt)
    ak, bk, ck, dk, _ = slycot.sb10fd(gs.nstates, 3, 3, 1, 1, gamma, np.asarray(P.A),
                                      np.asarray(P.B), np.asarray(P.C), np.asarray(P.D))
    return ct.ss(ak, bk, ck, dk), gamma, float(gamma_opt)


def synthesize_point(model: PlaneModel, servo: Servo, design: ClassicalDesign, *,
                     crossover_rad_s: float, phase_margin_deg: float, dt: float) -> dict:
    """K_inf F of one flight point, discrete (Tustin): {"A", "B", "C", "D", "gamma",
    "gamma_opt"} (module docstring)."""
    gs = shaped_plant(model, servo, design, crossover_rad_s=crossover_rad_s,
                      phase_margin_deg=phase_margin_deg, dt=dt)
    k, gamma, gamma_opt = hinf_controller(gs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        kf = ct.ss(ct.sample_system(k, dt, "tustin")
                   * ct.sample_system(ct.ss(ct.tf(*design.tf())), dt, "tustin"))
    return {"A": np.asarray(kf.A).tolist(), "B": np.asarray(kf.B).tolist(),
            "C": np.asarray(kf.C).tolist(), "D": np.asarray(kf.D).tolist(),
            "gamma": gamma, "gamma_opt": gamma_opt}


def robust_table(vehicle: Vehicle, plane: str = "pitch", *, rate_hz: float = DEFAULT_RATE_HZ
                 ) -> list[dict]:
    """One synthesised K_inf F per flight-time point of the table (cached)."""
    design = classical_design(vehicle, rate_hz=rate_hz)

    def compute() -> list[dict]:
        out = []
        for t in vehicle.times:
            st = vehicle.at(float(t))
            out.append(synthesize_point(
                st.plane(plane), st.servo, design, crossover_rad_s=vehicle.crossover_rad_s,
                phase_margin_deg=vehicle.phase_margin_deg, dt=1.0 / rate_hz))
        return out

    shaping = "-".join(f"{x:.6g}" for x in (design.omega_f, design.zeta_f, design.omega_z,
                                             design.ratio))
    return cached(f"robust-{plane}-{shaping}", VERSION, vehicle, rate_hz, compute)


def bracket(times: np.ndarray, t: float) -> tuple[int, float]:
    """(i, lambda) of the blend at flight time ``t`` (module docstring)."""
    ts = [float(x) for x in times]
    if t <= ts[0]:
        return 0, 0.0
    if t >= ts[-1]:
        return len(ts) - 2, 1.0
    i = bisect.bisect_right(ts, t) - 1
    return i, (t - ts[i]) / (ts[i + 1] - ts[i])


def next_pair(pair: list[T], i_old: int, i: int, make: Callable[[int], T]) -> list[T]:
    """The two controllers bracketing interval ``i`` of the table, from those of ``i_old``:
    moving on by one, the later one keeps running (its state carries over)."""
    if i == i_old + 1 and pair:
        return [pair[1], make(i + 1)]
    return [make(i), make(i + 1)]


def _entry_ss(e: dict, dt: float, weight: float = 1.0) -> StateSpace:
    return StateSpace(np.array(e["A"]), np.array(e["B"]), weight * np.array(e["C"]),
                      weight * np.array(e["D"]), dt)


def robust_controller_ss(vehicle: Vehicle, t: float, *, plane: str = "pitch",
                         rate_hz: float = DEFAULT_RATE_HZ) -> StateSpace:
    """(q_T, theta_T) -> u of the robust design at flight time ``t`` (blend included)."""
    dt = 1.0 / rate_hz
    table = robust_table(vehicle, plane, rate_hz=rate_hz)
    i, lam = bracket(vehicle.times, float(t))
    kf = _entry_ss(table[i], dt, 1.0 - lam) if lam < 1.0 else None
    if lam > 0.0:
        k1 = _entry_ss(table[i + 1], dt, lam)
        kf = k1 if kf is None else parallel(kf, k1)
    st = vehicle.at(float(t))
    g = resolved_gains(st.plane(plane), st.servo, classical_design(vehicle, rate_hz=rate_hz),
                       crossover_rad_s=vehicle.crossover_rad_s,
                       phase_margin_deg=vehicle.phase_margin_deg)
    return parallel(series(series(select(0, 2, dt), kf), gain(-g.k_q, dt)),
                    series(series(select(1, 2, dt), kf), gain(-g.k_theta, dt)))


class BlendedController:
    """The streaming blend of two adjacent K_inf F on one signal (module docstring)."""

    def __init__(self, table: list[dict], times: np.ndarray):
        self.table, self.times = table, times
        self.i = -1
        self.lam = 0.0
        self.pair: list[StreamingFilter] = []

    def _filter(self, j: int) -> StreamingFilter:
        e = self.table[j]
        return StreamingFilter(np.array(e["A"]), np.array(e["B"]), np.array(e["C"]),
                               np.array(e["D"]))

    def schedule(self, t: float) -> None:
        i, self.lam = bracket(self.times, t)
        if i != self.i:
            self.pair, self.i = next_pair(self.pair, self.i, i, self._filter), i

    def step(self, x: float) -> float:
        a, b = self.pair
        return (1.0 - self.lam) * a.step(x) + self.lam * b.step(x)
