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
applied between sub-steps: after each sub-step the increment of delta is limited to
rate_max h, delta' is clamped to the rate limit and delta to the deflection limit
(delta' zeroed when pushing outward).  Commands are clamped
to the deflection limit before they enter the delay line; both clamps are counted.

Coefficients vary with flight time; the discretization is refreshed every
``model_update_s`` of flight time (piecewise-constant coefficients in between) and at
the start and end of plant faults (:mod:`flv_ros.core.faults`: reduced actuator limit,
modal-frequency shift or jump).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np
from scipy.linalg import expm

from flv_ros.core import faults as fault_schedule
from flv_ros.core.scenario import Scenario
from flv_ros.core.vehicle import PlaneModel, Servo, Vehicle, VehicleState

NX = 11  # states per plane
NW = 4  # exogenous inputs per plane: alpha_w, d1, d2, d3
NOISE_BLOCK = 1024  # buffet noise is drawn in blocks of this many ticks
I_Q, I_THETA, I_G, I_GDOT, I_DELTA, I_DRATE = 1, 2, slice(3, 6), slice(6, 9), 9, 10


@dataclass(slots=True)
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
    gamma: np.ndarray  # (substeps, 22, 12): inputs [u[k-n-1] (2), u[k-n] (2), w (8)]
    step: np.ndarray  # (substeps, 22, 34) = [phi | gamma_i]: one product per sub-step
    omega: np.ndarray  # (2, 3)
    sigma: np.ndarray  # (2, 3)
    modal: np.ndarray  # (2, 2, 3) = [plane][omega, sigma][mode]


def discretize(
    state: VehicleState, *, dt: float, substeps: int, delay_frac: float
) -> Discretization:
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
            # old input on [a, split), new input on [split, b)
            split = min(max(delay_frac, a), b)
            if split <= a:
                g_new[i, sl, p] = gw[:, 0]
            elif split >= b:
                g_old[i, sl, p] = gw[:, 0]
            else:
                ph_after, g_after = zoh_integral(A, b_u[:, None], b - split)
                _, g_before = zoh_integral(A, b_u[:, None], split - a)
                g_old[i, sl, p] = (ph_after @ g_before)[:, 0]
                g_new[i, sl, p] = g_after[:, 0]
    omega = np.stack([state.pitch.omega, state.yaw.omega])
    sigma = np.stack([state.pitch.sigma, state.yaw.sigma])
    gamma = np.concatenate([g_old, g_new, np.broadcast_to(g_w, (substeps, *g_w.shape))], axis=2)
    step = np.concatenate([np.broadcast_to(phi, (substeps, *phi.shape)), gamma], axis=2)
    modal = np.stack([omega, sigma], axis=1)
    return Discretization(phi, gamma, np.ascontiguousarray(step), modal[:, 0], modal[:, 1], modal)


def apply_plant_faults(
    state: VehicleState, faults: tuple[fault_schedule.Fault, ...], t: float
) -> VehicleState:
    """The frozen-time model with the modal-frequency faults active at ``t`` applied."""
    shifts = fault_schedule.active(faults, "mode_shift", t)
    jumps = fault_schedule.active(faults, "frequency_jump", t)
    if not shifts and not jumps:
        return state
    planes = []
    for p, model in enumerate((state.pitch, state.yaw)):
        scale = np.ones(3)
        for f in jumps:
            scale *= f.factor
        for f in shifts:
            if f.plane == p:
                scale[f.mode] *= f.factor
        planes.append(replace(model, omega=model.omega * scale))
    return replace(state, pitch=planes[0], yaw=planes[1])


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
        # ticks where a plant fault starts or ends: the model is refreshed there
        self._fault_ticks = {
            int(round(t * self.rate_hz))
            for t in fault_schedule.boundaries(
                scenario.faults, ("actuator_limit", "mode_shift", "frequency_jump"))
        }
        self.max_deflection = servo.max_deflection_rad
        self.max_rate = servo.max_rate_rad_s
        self._has_buffet = bool(np.any(scenario.modal_excitation > 0.0))
        self._turb_decay = math.exp(-self.dt / scenario.turbulence_tau_s)
        self._turb_gain = scenario.turbulence_rad * math.sqrt(1.0 - self._turb_decay**2)
        self.reset()

    def reset(self) -> None:
        """Back to tick 0: zero state, empty delay line, generators re-seeded."""
        seed = self.scenario.seed
        self._rng_buffet = np.random.default_rng([seed, 1])
        self._rng_turb = np.random.default_rng([seed, 3])
        self._buffet_block = np.zeros((0, 6))
        self._buffet_i = 0
        self._turb = np.zeros(2)
        self.command_clamps = 0
        self.servo_clamps = 0
        self.k = 0
        # state and inputs side by side: x[k+1] = [phi | gamma] @ [x; v] in one product
        self._xv = np.zeros(2 * NX + 4 + 2 * NW)
        self._x_next = np.zeros(2 * NX)
        self._commands: deque[tuple[float, float]] = deque(
            [(0.0, 0.0)] * (self.delay_ticks + 2), maxlen=self.delay_ticks + 2
        )
        self._disc: Discretization | None = None
        self._refresh()
        self._wind_now = self.wind(0.0)

    def _refresh(self) -> None:
        t = self.k * self.dt
        state = apply_plant_faults(self.vehicle.at(self.scenario.flight_time(t)),
                                   self.scenario.faults, t)
        limits = [f.limit_rad for f in fault_schedule.active(self.scenario.faults,
                                                             "actuator_limit", t)]
        self.max_deflection = min([self.vehicle.servo.max_deflection_rad, *limits])
        self._disc = discretize(
            state, dt=self.dt, substeps=self.substeps, delay_frac=self.delay_frac,
        )

    @property
    def x(self) -> np.ndarray:
        """The state vector (22,): pitch block then yaw block (read-only view)."""
        view = self._xv[: 2 * NX]
        view.flags.writeable = False
        return view

    @property
    def state_view(self) -> np.ndarray:
        """The state as (2, NX) (a view: copy it to keep it across steps)."""
        return self._xv[: 2 * NX].reshape(2, NX)

    @property
    def modal_view(self) -> np.ndarray:
        """(2, 2, 3): true omega and sigma of the model in use, per plane."""
        return self._disc.modal

    @property
    def t(self) -> float:
        return self.k * self.dt

    def wind(self, t: float) -> np.ndarray:
        """Wind angle (pitch, yaw) at scenario time ``t``: gusts plus turbulence (rad)."""
        w = self._turb.copy()
        if not self.scenario.gusts:
            return w
        for gust in self.scenario.gusts:
            tau = t - gust.start_s
            if 0.0 <= tau <= gust.duration_s:
                p = 0 if gust.plane == "pitch" else 1
                phase = 2.0 * math.pi * tau / gust.duration_s
                w[p] += 0.5 * gust.amplitude_rad * (1.0 - math.cos(phase))
        return w

    def truth(self) -> PlantTruth:
        """The state at the current tick (views of a copy: later steps never change it)."""
        xs = self._xv[: 2 * NX].copy().reshape(2, NX)
        d = self._disc
        t = self.k * self.dt
        return PlantTruth(
            k=self.k,
            t=t,
            flight_time=self.scenario.flight_time(t),
            rigid=xs[:, 0:3],
            g=xs[:, I_G],
            g_dot=xs[:, I_GDOT],
            delta=xs[:, I_DELTA],
            delta_rate=xs[:, I_DRATE],
            omega=d.omega,
            sigma=d.sigma,
            wind=self._wind_now,
        )

    def _buffet(self) -> np.ndarray:
        """Next white modal force sample (6,), drawn in blocks from its own generator."""
        if self._buffet_i >= self._buffet_block.shape[0]:
            self._buffet_block = self._rng_buffet.standard_normal((NOISE_BLOCK, 6)) * np.tile(
                self.scenario.modal_excitation, 2)
            self._buffet_i = 0
        row = self._buffet_block[self._buffet_i]
        self._buffet_i += 1
        return row

    def step(self, command: np.ndarray) -> PlantTruth:
        """Apply the deflection command (pitch, yaw; rad) for one tick and advance."""
        u0, u1 = float(command[0]), float(command[1])
        if not (math.isfinite(u0) and math.isfinite(u1)):
            u0 = u0 if math.isfinite(u0) else 0.0  # a non-finite command is treated as 0
            u1 = u1 if math.isfinite(u1) else 0.0
            self.command_clamps += 1
        lim = self.max_deflection
        if self.limits and (abs(u0) > lim or abs(u1) > lim):
            u0, u1 = min(max(u0, -lim), lim), min(max(u1, -lim), lim)
            self.command_clamps += 1
        cmds = self._commands
        cmds.append((u0, u1))
        xv = self._xv
        o = 2 * NX  # inputs start here
        (xv[o], xv[o + 1]), (xv[o + 2], xv[o + 3]) = cmds[0], cmds[1]
        xv[o + 4], xv[o + 4 + NW] = self._wind_now
        if self._has_buffet:
            b = self._buffet()
            xv[o + 5:o + 8] = b[:3]
            xv[o + 5 + NW:o + 8 + NW] = b[3:]
        d = self._disc
        nxt = self._x_next
        for i in range(self.substeps):
            prev = (float(xv[I_DELTA]), float(xv[NX + I_DELTA]))
            np.dot(d.step[i], xv, out=nxt)
            xv[:o] = nxt
            if self.limits:
                self._clamp_servo(xv, prev)
        sc = self.scenario
        if sc.turbulence_rad > 0.0:
            kick = self._turb_gain * self._rng_turb.standard_normal(2)
            self._turb = self._turb_decay * self._turb + kick
        self.k += 1
        if (self.k % self.update_every == 0 and not self.scenario.frozen_time) or (
            self.k in self._fault_ticks
        ):
            self._refresh()
        self._wind_now = self.wind(self.k * self.dt)
        return self.truth()

    def _clamp_servo(self, x: np.ndarray, prev: tuple[float, float]) -> None:
        """Rate limit (on delta' and on the sub-step's increment), then deflection limit."""
        rate_lim, lim = self.max_rate, self.max_deflection
        step_lim = rate_lim * self.dt / self.substeps
        for p in (0, 1):
            i_d, i_r = p * NX + I_DELTA, p * NX + I_DRATE
            clamped = False
            rate, defl = float(x[i_r]), float(x[i_d])
            inc = defl - prev[p]
            if inc > step_lim or inc < -step_lim:
                x[i_d] = defl = prev[p] + (step_lim if inc > 0.0 else -step_lim)
                clamped = True
            if rate > rate_lim or rate < -rate_lim:
                x[i_r] = rate = rate_lim if rate > 0.0 else -rate_lim
                clamped = True
            if defl > lim or defl < -lim:
                x[i_d] = defl = lim if defl > 0.0 else -lim
                if rate * defl > 0.0:
                    x[i_r] = 0.0
                clamped = True
            if clamped:
                self.servo_clamps += 1
