"""Plant: rigid pitch/yaw, three bending modes per plane and the TVC servo.

State per plane (11)::

    x = [alpha, q, theta, g1, g2, g3, g1', g2', g3', delta, delta']

with the rigid dynamics and bending of :mod:`flv_ros.core.vehicle` (Eq. 1, 5), theta' = q,
and the servo ``delta'' = omega_n^2 (u(t - tau) - delta) - 2 zeta_s omega_n delta'``.
The actual deflection ``delta`` drives both the rigid body and the modes.  Exogenous
inputs, held over a tick: the wind angle alpha_w and a white modal (buffet) force d_j.

Discretization is exact for the linear part (zero-order hold by the matrix exponential of
the augmented matrix [[A, B], [0, 0]]).  The transport delay tau = n T + tau_f (n whole
ticks, 0 <= tau_f < T) is exact too: over tick k the servo sees u[k-n-1] during the first
tau_f seconds and u[k-n] afterwards, so::

    x[k+1] = Phi x[k] + Gamma_old u[k-n-1] + Gamma_new u[k-n] + Gamma_w w[k]

With ``substeps`` > 1 the tick is split so the servo limits (deflection, rate) are
applied between sub-steps: after each sub-step delta' is clamped to the rate limit and
delta to the deflection limit (delta' zeroed when pushing outward).  Commands are clamped
to the deflection limit before they enter the delay line; both clamps are counted.

Coefficients vary with flight time; the discretization is refreshed every
``model_update_s`` of flight time (piecewise-constant coefficients in between).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from flv_ros.core.scenario import Scenario
from flv_ros.core.vehicle import PlaneModel, Servo, Vehicle, VehicleState

NX = 11  # states per plane
NW = 4  # exogenous inputs per plane: alpha_w, d1, d2, d3
I_Q, I_THETA, I_G, I_GDOT, I_DELTA, I_DRATE = 1, 2, slice(3, 6), slice(6, 9), 9, 10


@dataclass(frozen=True)
class PlantTruth:
    """Truth at one tick, both planes (index 0 = pitch, 1 = yaw).

    ``rigid[p] = (alpha, q, theta)`` (rad, rad/s, rad); ``g``, ``g_dot`` modal coordinates
    (m, m/s); ``delta`` actual deflection (rad); ``omega`` true modal frequencies (rad/s);
    ``sigma`` mode slopes at the INS (rad/m); ``wind`` wind angle (rad).
    """

    k: int
    t: float
    flight_time: float
    rigid: np.ndarray  # (2, 3)
    g: np.ndarray  # (2, 3)
    g_dot: np.ndarray  # (2, 3)
    delta: np.ndarray  # (2,)
    delta_rate: np.ndarray  # (2,)
    omega: np.ndarray  # (2, 3)
    sigma: np.ndarray  # (2, 3)
    wind: np.ndarray  # (2,)

    @property
    def q_r(self) -> np.ndarray:
        """Rigid body rates (pitch q, yaw r), rad/s."""
        return self.rigid[:, 1]

    @property
    def theta_r(self) -> np.ndarray:
        """Rigid attitude angles (pitch, yaw), rad."""
        return self.rigid[:, 2]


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
    gamma_old: np.ndarray  # (substeps, 22, 2)  input u[k-n-1]
    gamma_new: np.ndarray  # (substeps, 22, 2)  input u[k-n]
    gamma_w: np.ndarray  # (22, 8)
    omega: np.ndarray
    sigma: np.ndarray


def discretize(state: VehicleState, *, dt: float, substeps: int, delay_frac: float) -> Discretization:
    """Exact sub-step matrices at one frozen flight time (see module docstring)."""
    h = dt / substeps
    phi = np.zeros((2 * NX, 2 * NX))
    g_old = np.zeros((substeps, 2 * NX, 2))
    g_new = np.zeros((substeps, 2 * NX, 2))
    g_w = np.zeros((2 * NX, 2 * NW))
    for p, model in enumerate((state.pitch, state.yaw)):
        A, b_u, E = plane_matrices(model, state.servo)
        sl = slice(p * NX, (p + 1) * NX)
        ph, gw = zoh_integral(A, np.column_stack([b_u, E]), h)
        phi[sl, sl] = ph
        g_w[sl, p * NW:(p + 1) * NW] = gw[:, 1:]
        for i in range(substeps):
            a, b = i * h, (i + 1) * h
            # old input on [a, min(b, tau_f)), new input on [max(a, tau_f), b)
            split = min(max(delay_frac, a), b)
            if split > a:
                ph_after, _ = zoh_integral(A, b_u[:, None], b - split)
                _, g_part = zoh_integral(A, b_u[:, None], split - a)
                g_old[i, sl, p] = (ph_after @ g_part)[:, 0]
            if b > split:
                _, g_part = zoh_integral(A, b_u[:, None], b - split)
                g_new[i, sl, p] = g_part[:, 0]
    omega = np.stack([state.pitch.omega, state.yaw.omega])
    sigma = np.stack([state.pitch.sigma, state.yaw.sigma])
    return Discretization(phi, g_old, g_new, g_w, omega, sigma)


class Plant:
    """The vehicle plant, stepped once per tick at ``rate_hz``.

    Parameters
    ----------
    vehicle, scenario:
        What to fly; the scenario gives the flight-time window, wind and modal excitation.
    rate_hz:
        Tick rate (Hz); defaults to the scenario's.
    substeps:
        Sub-steps per tick between which the servo limits are applied.
    limits:
        Apply the servo's deflection and rate limits (off for linear analysis).
    """

    def __init__(
        self,
        vehicle: Vehicle,
        scenario: Scenario,
        *,
        rate_hz: float | None = None,
        substeps: int = 2,
        limits: bool = True,
    ):
        self.vehicle = vehicle
        self.scenario = scenario
        self.rate_hz = float(rate_hz or scenario.rate_hz)
        self.dt = 1.0 / self.rate_hz
        self.substeps = int(substeps)
        self.limits = limits
        servo = vehicle.servo
        ticks = servo.delay_s * self.rate_hz
        self.delay_ticks = int(np.floor(ticks + 1e-9))
        frac = (ticks - self.delay_ticks) * self.dt
        self.delay_frac = frac if frac > 1e-12 else 0.0
        self.update_every = max(1, int(round(scenario.model_update_s * self.rate_hz)))
        self.max_deflection = servo.max_deflection_rad
        self.max_rate = servo.max_rate_rad_s
        self._rng = np.random.default_rng([scenario.seed, 1])
        self._turb = np.zeros(2)
        self.command_clamps = 0
        self.servo_clamps = 0
        self.reset()

    def reset(self) -> None:
        self.k = 0
        self.x = np.zeros(2 * NX)
        self._commands: deque[np.ndarray] = deque(
            [np.zeros(2)] * (self.delay_ticks + 2), maxlen=self.delay_ticks + 2
        )
        self._disc: Discretization | None = None
        self._refresh()

    def _refresh(self) -> None:
        t_flight = self.scenario.flight_time(self.k * self.dt)
        self._disc = discretize(
            self.vehicle.at(t_flight), dt=self.dt, substeps=self.substeps,
            delay_frac=self.delay_frac,
        )

    @property
    def t(self) -> float:
        return self.k * self.dt

    def wind(self, t: float) -> np.ndarray:
        """Wind angle (pitch, yaw) at scenario time ``t``: gusts plus turbulence (rad)."""
        w = self._turb.copy()
        for gust in self.scenario.gusts:
            tau = t - gust.start_s
            if 0.0 <= tau <= gust.duration_s:
                p = 0 if gust.plane == "pitch" else 1
                w[p] += 0.5 * gust.amplitude_rad * (1.0 - np.cos(2.0 * np.pi * tau / gust.duration_s))
        return w

    def truth(self) -> PlantTruth:
        """The state at the current tick."""
        xs = self.x.reshape(2, NX)
        d = self._disc
        return PlantTruth(
            k=self.k,
            t=self.t,
            flight_time=self.scenario.flight_time(self.t),
            rigid=xs[:, 0:3].copy(),
            g=xs[:, I_G].copy(),
            g_dot=xs[:, I_GDOT].copy(),
            delta=xs[:, I_DELTA].copy(),
            delta_rate=xs[:, I_DRATE].copy(),
            omega=d.omega.copy(),
            sigma=d.sigma.copy(),
            wind=self.wind(self.t),
        )

    def step(self, command: np.ndarray) -> PlantTruth:
        """Apply the deflection command (pitch, yaw; rad) for one tick and advance."""
        u = np.asarray(command, dtype=float).reshape(2)
        if not np.all(np.isfinite(u)):
            u = np.where(np.isfinite(u), u, 0.0)  # a non-finite command is treated as 0
            self.command_clamps += 1
        if self.limits and np.any(np.abs(u) > self.max_deflection):
            u = np.clip(u, -self.max_deflection, self.max_deflection)
            self.command_clamps += 1
        self._commands.append(u)
        u_old, u_new = self._commands[0], self._commands[1]
        sc = self.scenario
        w = np.zeros(2 * NW)
        w[[0, NW]] = self.wind(self.t)
        if np.any(sc.modal_excitation > 0.0):
            noise = self._rng.standard_normal(6) * np.tile(sc.modal_excitation, 2)
            w[1:4], w[NW + 1:NW + 4] = noise[:3], noise[3:]
        d = self._disc
        xw = d.gamma_w @ w  # exogenous inputs held over the tick, so over each sub-step
        x = self.x
        for i in range(self.substeps):
            x = d.phi @ x + d.gamma_old[i] @ u_old + d.gamma_new[i] @ u_new + xw
            if self.limits:
                x = self._clamp_servo(x)
        self.x = x
        if sc.turbulence_rad > 0.0:
            a = np.exp(-self.dt / sc.turbulence_tau_s)
            kick = sc.turbulence_rad * np.sqrt(1.0 - a * a) * self._rng.standard_normal(2)
            self._turb = a * self._turb + kick
        self.k += 1
        if self.k % self.update_every == 0:
            self._refresh()
        return self.truth()

    def _clamp_servo(self, x: np.ndarray) -> np.ndarray:
        for p in (0, 1):
            i_d, i_r = p * NX + I_DELTA, p * NX + I_DRATE
            clamped = False
            if x[i_r] > self.max_rate or x[i_r] < -self.max_rate:
                x[i_r] = self.max_rate if x[i_r] > 0 else -self.max_rate
                clamped = True
            if x[i_d] > self.max_deflection or x[i_d] < -self.max_deflection:
                x[i_d] = self.max_deflection if x[i_d] > 0 else -self.max_deflection
                if x[i_r] * x[i_d] > 0.0:
                    x[i_r] = 0.0
                clamped = True
            if clamped:
                self.servo_clamps += 1
        return x
