"""Plant: rigid pitch/yaw, three bending modes per plane and the TVC servo.

State per plane (11)::

    x = [alpha, q, theta, g1, g2, g3, g1', g2', g3', delta, delta']

with the rigid dynamics and bending of :mod:`flv_ros.core.vehicle` (Eq. 1, 5), theta' = q,
and the servo ``delta'' = omega_n^2 (u(t - tau) - delta) - 2 zeta_s omega_n delta'``.
The actual deflection ``delta`` drives both the rigid body and the modes.  Exogenous
inputs, held over a tick: the wind angle alpha_w and a white modal (buffet) force d_j.

Discretization (:mod:`flv_ros.core.plant_zoh`) is exact for the linear part (zero-order
hold by the matrix exponential of the augmented matrix [[A, B], [0, 0]]).  The transport
delay tau = n T + tau_f (n whole ticks, 0 <= tau_f < T) is exact too: over tick k the
servo sees u[k-n-1] during the first tau_f seconds and u[k-n] afterwards, so::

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
from dataclasses import replace

import numpy as np

from flv_ros.core import faults as fault_schedule
from flv_ros.core.noise import NOISE_BLOCK, BlockNormals
from flv_ros.core.plant_truth import PlantTruth
from flv_ros.core.plant_zoh import (
    I_DELTA,
    I_DRATE,
    I_G,
    I_GDOT,
    I_Q,
    I_THETA,
    NS,
    NW,
    NX,
    O_NEW,
    O_OLD,
    O_W,
    Discretization,
    discretize,
    plane_matrices,
    zoh_integral,
)
from flv_ros.core.scenario import Scenario
from flv_ros.core.vehicle import Vehicle, VehicleState

__all__ = ["I_DELTA", "I_DRATE", "I_G", "I_GDOT", "I_Q", "I_THETA", "NOISE_BLOCK", "NS", "NW",
           "NX", "O_NEW", "O_OLD", "O_W", "Discretization", "Plant", "PlantTruth",
           "apply_plant_faults", "discretize", "plane_matrices", "zoh_integral"]

TWO_PI = 2.0 * math.pi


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
        self._step_lim = self.max_rate * self.dt / self.substeps  # delta increment per sub-step
        self._has_buffet = bool(np.any(scenario.modal_excitation > 0.0))
        # (start, duration, plane index, amplitude / 2) of each (1 - cos) gust
        self._gusts = tuple((g.start_s, g.duration_s, 0 if g.plane == "pitch" else 1,
                             0.5 * g.amplitude_rad) for g in scenario.gusts)
        self._turb_decay = math.exp(-self.dt / scenario.turbulence_tau_s)
        self._turb_gain = scenario.turbulence_rad * math.sqrt(1.0 - self._turb_decay**2)
        self.reset()

    def reset(self) -> None:
        """Back to tick 0: zero state, empty delay line, generators re-seeded."""
        seed = self.scenario.seed
        self._rng_buffet = np.random.default_rng([seed, 1])
        self._turb_noise = BlockNormals(np.random.default_rng([seed, 3]), 2)
        self._buffet_block = np.zeros((0, 2 * NW))
        self._buffet_i = 0
        self._turb = (0.0, 0.0)
        self.command_clamps = 0
        self.servo_clamps = 0
        self.k = 0
        # state and inputs side by side: x[k+1] = [phi | gamma] @ [x; v] in one product
        self._xv = np.zeros(NS + 4 + 2 * NW)
        self._scratch = np.zeros(NS)
        # the state at tick k: a fresh array per tick (truths wrap it without a copy) and,
        # when the limits are on, the same values as floats (the clamps read them)
        self._snap = np.zeros(NS)
        self._xl: list[float] | None = [0.0] * NS
        self._commands: deque[tuple[float, float]] = deque(
            [(0.0, 0.0)] * (self.delay_ticks + 2), maxlen=self.delay_ticks + 2
        )
        self._disc: Discretization | None = None
        self._refresh()
        self._wind_now = self._wind_at(0.0)

    def _refresh(self) -> None:
        k = self.k
        # the next tick where the model changes: a periodic update (flight time moves) or
        # the start or end of a plant fault
        ahead = [f for f in self._fault_ticks if f > k]
        if not self.scenario.frozen_time:
            ahead.append((k // self.update_every + 1) * self.update_every)
        self._next_refresh = min(ahead, default=-1)
        t = k * self.dt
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
        view = self._xv[:NS]
        view.flags.writeable = False
        return view

    @property
    def snapshot(self) -> np.ndarray:
        """The state (22,) at the current tick, an array the plant never writes again."""
        return self._snap

    @property
    def state_list(self) -> list[float]:
        """The state at the current tick as 22 Python floats (do not modify)."""
        if self._xl is None:
            self._xl = self._snap.tolist()
        return self._xl

    @property
    def modal_view(self) -> np.ndarray:
        """(2, 2, 3): true omega and sigma of the model in use, per plane."""
        return self._disc.modal

    @property
    def sigma_list(self) -> tuple[float, ...]:
        """Mode slopes at the INS of the model in use, 6 floats (pitch modes, yaw modes)."""
        return self._disc.sigma_list

    @property
    def t(self) -> float:
        return self.k * self.dt

    def wind(self, t: float) -> np.ndarray:
        """Wind angle (pitch, yaw) at scenario time ``t``: gusts plus turbulence (rad)."""
        return np.array(self._wind_at(t))

    def _wind_at(self, t: float) -> tuple[float, float]:
        w = list(self._turb)
        for start, duration, p, half_amplitude in self._gusts:
            tau = t - start
            if 0.0 <= tau <= duration:
                phase = TWO_PI * tau / duration
                w[p] += half_amplitude * (1.0 - math.cos(phase))
        return w[0], w[1]

    def truth(self) -> PlantTruth:
        """The state at the current tick (views of a snapshot: later steps never change it)."""
        d = self._disc
        t = self.k * self.dt
        return PlantTruth.from_state(self.k, t, self.scenario.flight_time(t), self._snap,
                                     d.omega, d.sigma, self._wind_now)

    def _new_buffet_block(self) -> None:
        """Next NOISE_BLOCK white modal force samples, from their own generator (6 per
        tick), laid out as the exogenous inputs (8 per tick) with the wind slots zero."""
        draw = self._rng_buffet.standard_normal((NOISE_BLOCK, 6)) * np.tile(
            self.scenario.modal_excitation, 2)
        block = np.zeros((NOISE_BLOCK, 2 * NW))
        block[:, 1:NW] = draw[:, :3]
        block[:, NW + 1:] = draw[:, 3:]
        self._buffet_block = block
        self._buffet_i = 0


    def step(self, command: np.ndarray) -> PlantTruth:
        """Apply the deflection command (pitch, yaw; rad) for one tick and advance."""
        self.advance(command)
        d = self._disc  # truth() inlined: one call less per tick
        t = self.k * self.dt
        return PlantTruth.from_state(self.k, t, self.scenario.flight_time(t), self._snap,
                                     d.omega, d.sigma, self._wind_now)

    def advance(self, command: np.ndarray) -> None:
        """:meth:`step` without building the truth (the offline loop reads the snapshot)."""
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
        if self._has_buffet:
            i = self._buffet_i
            if i >= self._buffet_block.shape[0]:
                self._new_buffet_block()
                i = 0
            xv[O_W:] = self._buffet_block[i]  # modal forces in place, wind slots 0 (set next)
            self._buffet_i = i + 1
        (xv[O_OLD], xv[O_OLD + 1]), (xv[O_NEW], xv[O_NEW + 1]) = cmds[0], cmds[1]
        xv[O_W], xv[O_W + NW] = self._wind_now
        steps = self._disc.steps
        last = len(steps) - 1
        if not self.limits and last == 0:  # linear analysis: one product per tick
            nxt = np.dot(steps[0], xv)
            xv[:NS] = nxt
            xl = None
        elif self.limits:
            xl = self._xl
            step_lim, rate_lim, lim = self._step_lim, self.max_rate, self.max_deflection
            for i, m in enumerate(steps):
                p0, p1 = xl[I_DELTA], xl[NX + I_DELTA]
                nxt = np.dot(m, xv) if i == last else np.dot(m, xv, self._scratch)
                xl = nxt.tolist()
                d0, d1 = xl[I_DELTA], xl[NX + I_DELTA]
                r0, r1 = xl[I_DRATE], xl[NX + I_DRATE]
                # the common case, no limit reached, tested first on plain floats
                if not (-step_lim <= d0 - p0 <= step_lim and -step_lim <= d1 - p1 <= step_lim
                        and -rate_lim <= r0 <= rate_lim and -rate_lim <= r1 <= rate_lim
                        and -lim <= d0 <= lim and -lim <= d1 <= lim):
                    self._clamp_servo(nxt, xl, (p0, p1))
                xv[:NS] = nxt
        else:
            for i, m in enumerate(steps):
                nxt = np.dot(m, xv) if i == last else np.dot(m, xv, self._scratch)
                xv[:NS] = nxt
            xl = None
        self._snap, self._xl = nxt, xl  # nxt is fresh: the plant never writes it again
        if self._turb_gain > 0.0:
            n0, n1 = self._turb_noise.next()
            t0, t1 = self._turb
            self._turb = (self._turb_decay * t0 + self._turb_gain * n0,
                          self._turb_decay * t1 + self._turb_gain * n1)
        k = self.k = self.k + 1
        if k == self._next_refresh:
            self._refresh()
        self._wind_now = self._wind_at(k * self.dt) if self._gusts else self._turb

    def _clamp_servo(self, x: np.ndarray, xl: list[float], prev: tuple[float, float]) -> None:
        """Rate limit (on delta' and on the sub-step's increment), then deflection limit.

        Writes the clamped values into both the array ``x`` and its float copy ``xl``.
        """
        rate_lim, lim = self.max_rate, self.max_deflection
        step_lim = rate_lim * self.dt / self.substeps
        for p in (0, 1):
            i_d, i_r = p * NX + I_DELTA, p * NX + I_DRATE
            clamped = False
            rate, defl = xl[i_r], xl[i_d]
            inc = defl - prev[p]
            if inc > step_lim or inc < -step_lim:
                defl = prev[p] + (step_lim if inc > 0.0 else -step_lim)
                clamped = True
            if rate > rate_lim or rate < -rate_lim:
                rate = rate_lim if rate > 0.0 else -rate_lim
                clamped = True
            if defl > lim or defl < -lim:
                defl = lim if defl > 0.0 else -lim
                if rate * defl > 0.0:
                    rate = 0.0
                clamped = True
            if clamped:
                x[i_d] = xl[i_d] = defl
                x[i_r] = xl[i_r] = rate
                self.servo_clamps += 1
