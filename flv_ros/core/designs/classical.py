r"""``classical``: one fixed bending filter in the feedback path, rigid gains re-solved.

Filter (on q_T and theta_T before the rigid law, like ``notch``), fixed over the flight::

    F(s) = w_f^2 / (s^2 + 2 zeta_f w_f s + w_f^2) * (s / w_z + 1) / (s / (r w_z) + 1)

a second-order low-pass and a lag (r < 1) or lead (r > 1) stage, discretised by Tustin.
Rigid-gain re-solve (the rule ``proposed`` gets): the autopilot's closed-form rule
(:mod:`flv_ros.core.autopilot`) applied to G(s) F(s), so that the rigid loop with the
filter crosses 0 dB at the vehicle's w_c with its phase margin::

    K_theta + j w_c K_q = -e^{j PM} / (G(j w_c) F(j w_c))

Design procedure (what it optimises).  Over the Monte Carlo dispersion box (corners
omega x {0.7, 1.3}, zeta x {0.5, 2}, sigma x {0.8, 1.2}, all three modes together) at
every flight-time point of the vehicle table, maximise the worst closed-loop modal damping
relative to the structure's own, J = min over points, corners and modes of
zeta_cl,j / zeta_j, subject to every nominal loop being stable with the requirements'
rigid gain margins on both sides (its phase margin is fixed by the re-solve).  Where no
candidate keeps every corner stable, J = -2 + the fraction of stable corner loops: the
design then keeps as much of the box as the family can (the report shows it failing).
The candidates are the grid :data:`GRID` (w_f, zeta_f,
w_z, r); the best is kept.  J ~ 1 means gain stabilisation that leaves every mode its
structural damping in every corner; J > 1 a phase-stabilised mode damped by the loop.
The result is cached per vehicle content hash (:mod:`.cache`).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy import signal

from flv_ros.core.analysis.margins import margins, spectral_radius
from flv_ros.core.autopilot import AutopilotGains, rigid_attitude_response
from flv_ros.core.designs.cache import cached
from flv_ros.core.linear_loop import (
    StateSpace,
    closed_loop,
    gain,
    loop_at_input,
    parallel,
    plant_ss,
    select,
    series,
)
from flv_ros.core.requirements import Requirements, load_requirements
from flv_ros.core.scenario import DEFAULT_RATE_HZ
from flv_ros.core.vehicle import PLANES, PlaneModel, Servo, Vehicle, VehicleState

VERSION = 3
BOX = tuple(itertools.product((0.7, 1.3), (0.5, 2.0), (0.8, 1.2)))  # omega, zeta, sigma
GRID = tuple(itertools.product((11.0, 13.0, 15.0, 20.0, 25.0), (0.35, 0.5),
                               (25.0, 40.0, 60.0), (0.3, 0.45, 1.0)))


@dataclass(frozen=True)
class ClassicalDesign:
    """Filter parameters (module docstring) and the design's worst-case score J."""

    omega_f: float
    zeta_f: float
    omega_z: float
    ratio: float
    score: float = float("nan")

    def tf(self) -> tuple[np.ndarray, np.ndarray]:
        """(num, den) of F(s), highest power first."""
        wf, wz, wp = self.omega_f, self.omega_z, self.omega_z * self.ratio
        return (np.polymul([wf * wf], [1.0 / wz, 1.0]),
                np.polymul([1.0, 2.0 * self.zeta_f * wf, wf * wf], [1.0 / wp, 1.0]))

    def response(self, s: complex) -> complex:
        num, den = self.tf()
        return complex(np.polyval(num, s) / np.polyval(den, s))

    def discrete(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C, D) of the Tustin discretisation of F."""
        b, a = signal.bilinear(*self.tf(), fs=1.0 / dt)
        return signal.tf2ss(b, a)


def resolved_gains(model: PlaneModel, servo: Servo, design: ClassicalDesign, *,
                   crossover_rad_s: float, phase_margin_deg: float) -> AutopilotGains:
    """The autopilot rule applied to G F (module docstring)."""
    s = 1j * crossover_rad_s
    x = -np.exp(1j * np.radians(phase_margin_deg)) / (
        rigid_attitude_response(model, servo, s) * design.response(s))
    return AutopilotGains(k_theta=float(x.real), k_q=float(x.imag / crossover_rad_s))


def gain_corrections(state: VehicleState, gains: Sequence[AutopilotGains],
                     design: ClassicalDesign, vehicle: Vehicle) -> list[tuple[float, float]]:
    """(dK_theta, dK_q) per plane (PLANES order): the rigid gains re-solved around the
    filter (:func:`resolved_gains`) minus the autopilot's ``gains``."""
    out = []
    for p, name in enumerate(PLANES):
        g = resolved_gains(state.plane(name), state.servo, design,
                           crossover_rad_s=vehicle.crossover_rad_s,
                           phase_margin_deg=vehicle.phase_margin_deg)
        out.append((g.k_theta - gains[p].k_theta, g.k_q - gains[p].k_q))
    return out


def classical_controller_ss(model: PlaneModel, servo: Servo, design: ClassicalDesign,
                            dt: float, *, crossover_rad_s: float,
                            phase_margin_deg: float) -> StateSpace:
    """(q_T, theta_T) -> u of the classical design at one frozen flight time."""
    g = resolved_gains(model, servo, design, crossover_rad_s=crossover_rad_s,
                       phase_margin_deg=phase_margin_deg)
    f = StateSpace(*design.discrete(dt), dt)
    return parallel(series(series(select(0, 2, dt), f), gain(-g.k_q, dt)),
                    series(series(select(1, 2, dt), f), gain(-g.k_theta, dt)))


def corner_model(model: PlaneModel, corner: tuple[float, float, float]) -> PlaneModel:
    ws, zs, ss = corner
    return replace(model, omega=model.omega * ws, zeta=model.zeta * zs, sigma=model.sigma * ss)


def relative_damping(A: np.ndarray, model: PlaneModel, dt: float) -> np.ndarray:
    """zeta_cl,j / zeta_j of the eigenvalue nearest each mode of ``model``."""
    lam = np.linalg.eigvals(A).astype(complex)
    s = np.log(lam[np.abs(lam) > 1e-12]) / dt
    out = []
    for w, z in zip(model.omega, model.zeta, strict=True):
        i = int(np.argmin(np.abs(s - 1j * w)))
        out.append(-s[i].real / abs(s[i]) / z)
    return np.array(out)


def _controller(vehicle: Vehicle, t: float, design: ClassicalDesign, plane: str, dt: float
                ) -> tuple[PlaneModel, Servo, StateSpace]:
    st = vehicle.at(float(t))
    m = st.plane(plane)
    return m, st.servo, classical_controller_ss(
        m, st.servo, design, dt, crossover_rad_s=vehicle.crossover_rad_s,
        phase_margin_deg=vehicle.phase_margin_deg)


def score(vehicle: Vehicle, design: ClassicalDesign, req: Requirements, *,
          plane: str = "pitch", rate_hz: float = DEFAULT_RATE_HZ, floor: float = -np.inf) -> float:
    """J of the module docstring.  When some corner loop is unstable, J = -2 + the
    fraction of stable corner loops (in [-2, -1)); -inf when a nominal loop is unstable or
    its rigid gain margins fail.  Stops early, returning a value <= ``floor``, once J is
    known to be <= ``floor``."""
    dt = 1.0 / rate_hz
    worst = np.inf
    stable = total = 0
    loops = []
    for t in vehicle.times:
        m, servo, K = _controller(vehicle, t, design, plane, dt)
        loops.append((m, servo, K))
        if spectral_radius(closed_loop(plant_ss(m, servo, dt), K).A) >= 1.0:
            return -np.inf
    for m, servo, K in loops:
        for corner in BOX:
            mc = corner_model(m, corner)
            A = closed_loop(plant_ss(mc, servo, dt), K).A
            total += 1
            if spectral_radius(A) >= 1.0:
                if floor >= -1.0:
                    return -1.5
                continue
            stable += 1
            worst = min(worst, float(relative_damping(A, mc, dt).min()))
            if worst <= floor and stable == total:
                return worst
    j = float(worst) if stable == total else -2.0 + stable / total
    if j <= floor:
        return j
    for m, servo, K in loops:
        mg = margins(loop_at_input(plant_ss(m, servo, dt, rigid=True), K), n_grid=1500)
        if (mg.gain_margin_low_db < req.gain_margin_low_db
                or mg.gain_margin_high_db < req.gain_margin_high_db):
            return -np.inf
    return j


def synthesize(vehicle: Vehicle, req: Requirements | None = None, *,
               rate_hz: float = DEFAULT_RATE_HZ) -> ClassicalDesign:
    """The best candidate of :data:`GRID` (module docstring), no cache."""
    req = load_requirements() if req is None else req
    best = ClassicalDesign(*GRID[0], score=-np.inf)
    for p in GRID:
        j = score(vehicle, ClassicalDesign(*p), req, rate_hz=rate_hz, floor=best.score)
        if j > best.score:
            best = ClassicalDesign(*p, score=j)
    return best


def classical_design(vehicle: Vehicle, *, rate_hz: float = DEFAULT_RATE_HZ) -> ClassicalDesign:
    """The classical design of ``vehicle`` (cached per vehicle content hash)."""
    def compute() -> list[float]:
        d = synthesize(vehicle, rate_hz=rate_hz)
        return [d.omega_f, d.zeta_f, d.omega_z, d.ratio, d.score]

    return ClassicalDesign(*cached("classical", VERSION, vehicle, rate_hz, compute))


class StreamingFilter:
    """x[k+1] = A x + B u, y = C x + D u of a SISO discrete filter, one sample a call."""

    def __init__(self, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray):
        self.A, self.B = np.asarray(A, float), np.asarray(B, float).ravel()
        self.C, self.D = np.asarray(C, float).ravel(), float(np.asarray(D).ravel()[0])
        self.x = np.zeros(self.A.shape[0])

    def step(self, u: float) -> float:
        y = float(self.C @ self.x) + self.D * u
        self.x = self.A @ self.x + self.B * u
        return y
