r"""The joint-box dispersions of a whole-flight campaign, and its linearised damping score.

Enabled by ``dispersions: joint-box`` in a campaign file (:mod:`flv_ros.campaign.spec`).
On top of the Monte Carlo's draws (:func:`flv_ros.core.montecarlo.draw`, unchanged), run r
draws from a separate generator ``default_rng([S, r, JOINT_TAG])`` (so every existing draw
is the same with and without the joint box) the parameters of the robustness box
(:mod:`flv_ros.core.robustness.box`) that the Monte Carlo lacks:

* servo natural frequency omega_n x U(0.8, 1.2);
* extra transport delay: a whole number of ticks, uniform over {0, dt, ..., 10 ms}
  (the batched plant has no fractional delay: 0, 2, ..., 10 ms at 500 Hz);
* M_alpha independently of Z_alpha: x_ac x U(0.8, 1.2) (M_alpha = rho U^2 S x_ac
  Cz_alpha / (2 I), Z_alpha's aerodynamic part ~ Cz_alpha; with the Monte Carlo's
  Cz_alpha x U(0.8, 1.2), M_alpha spans x0.64 ... x1.44 and Z_alpha's aero part x0.8 ...
  x1.2: the box's +-20 % each, independently);
* buffet level: the scenario's modal excitation x 2^U(-1, 1) (sensor noise is already
  the Monte Carlo's x 2^U(-1, 1)).

The modal omega, zeta, sigma and K f (+-30 %, x0.5-2, +-20 %, +-20 %) are the Monte
Carlo's own.  The controller's frequency error eps of the box is not drawn: it is what the
flown estimator produces.

Linearised score (:func:`linear_damping`): at each flight-time point t_i of the vehicle
table inside the run's window, the closed loop of the run's dispersed pitch plant
(:func:`flv_ros.core.linear_loop.plant_ss` with the run's servo and delay) with the design's
controller on the nominal model (:func:`flv_ros.core.linear_loop.frozen_loop`; the
estimator-driven designs' :func:`~flv_ros.core.linear_loop.controller_ss` at omega_hat =
the run's true omega, i.e. linearised about a correct estimate) has eigenvalues z; per
mode the smallest damping of the poles near omega_j
(:func:`~flv_ros.core.robustness.evaluate.damping_from_eigs`), and the spectral radius.
A run fails the linear criterion when at some t_i the spectral radius is >= 1 or a mode's
damping is below the requirements' ``modal_damping_min``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from flv_ros.core.linear_loop import closed_loop, controller_ss, frozen_loop, plant_ss
from flv_ros.core.robustness.evaluate import damping_from_eigs
from flv_ros.core.scenario import Scenario
from flv_ros.core.vehicle import PlaneModel, Vehicle

JOINT_TAG = 0x4A42
ESTIMATE_DRIVEN = ("adaptive-notch", "proposed", "oracle")
# per-run result arrays added by the joint box (first axis: run), after RESULT_KEYS
JOINT_KEYS = ("lin_damping", "lin_radius", "joint_factors")


@dataclass(frozen=True)
class JointBox:
    """Half-ranges of the joint-box draws (module docstring)."""

    servo: float = 0.20
    delay_max_s: float = 0.010
    x_ac: float = 0.20
    buffet_log2: float = 1.0


def draw_joint(seed: int, r: int, jb: JointBox, rate_hz: float) -> dict:
    """The joint-box factors of run r (module docstring)."""
    g = np.random.default_rng([seed, r, JOINT_TAG])
    n_max = int(np.floor(jb.delay_max_s * rate_hz + 1e-9))
    return {"servo": float(g.uniform(1 - jb.servo, 1 + jb.servo)),
            "delay_s": int(g.integers(0, n_max + 1)) / rate_hz,
            "x_ac": float(g.uniform(1 - jb.x_ac, 1 + jb.x_ac)),
            "buffet": float(2.0 ** g.uniform(-jb.buffet_log2, jb.buffet_log2))}


def factors(joint: Sequence[dict]) -> np.ndarray:
    """(R, 4) array of the joint factors, columns servo_omega_scale, extra_delay_s,
    x_ac_scale, buffet_scale."""
    return np.array([[j["servo"], j["delay_s"], j["x_ac"], j["buffet"]] for j in joint])


def joint_scenario(sc: Scenario, j: dict) -> Scenario:
    """The run's scenario with its buffet level."""
    return sc.with_overrides(modal_excitation=sc.modal_excitation * j["buffet"])


def flight_points(vehicle: Vehicle, t0: float, t1: float) -> np.ndarray:
    """The vehicle table's flight times inside [t0, t1]."""
    t = np.asarray(vehicle.times, dtype=float)
    return t[(t >= t0 - 1e-9) & (t <= t1 + 1e-9)]


def linear_damping(bv, model: Vehicle, modes: Sequence[str], times: np.ndarray, *,
                   rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """(damping (R, M, T, 3), spectral radius (R, M, T)) of each run's linearised loops
    (module docstring); ``bv`` the runs' :class:`~flv_ros.core.batch.BatchVehicle`."""
    dt = 1.0 / rate_hz
    R, M, T = bv.n, len(modes), len(times)
    zeta = np.full((R, M, T, 3), np.nan)
    radius = np.full((R, M, T), np.nan)
    servos = [bv.servo(r) for r in range(R)]
    for ti, t in enumerate(times):
        pa = bv.plane_arrays(float(t), "pitch")
        fls = [frozen_loop(model, float(t), m, rate_hz=rate_hz) for m in modes]
        for r in range(R):
            pm = PlaneModel(A=pa["A"][r], B=pa["B"][r], E_wind=pa["E"][r],
                            omega=pa["omega"][r], zeta=pa["zeta"][r], sigma=pa["sigma"][r],
                            kf=pa["kf"][r])
            plant = plant_ss(pm, servos[r], dt)
            for mi, (m, fl) in enumerate(zip(modes, fls, strict=True)):
                ctrl = (controller_ss(m, fl.model, fl.servo, fl.gains, dt, omega_hat=pm.omega,
                                      omega_c=fl.omega_c) if m in ESTIMATE_DRIVEN else fl.ctrl)
                lam = np.linalg.eigvals(closed_loop(plant, ctrl).A)
                zeta[r, mi, ti] = damping_from_eigs(lam, pm.omega, dt)
                radius[r, mi, ti] = float(np.max(np.abs(lam)))
    return zeta, radius


def linear_failure(zeta: np.ndarray, radius: np.ndarray, zeta_min: float) -> np.ndarray:
    """(R, M) True where a run fails the linear criterion (module docstring)."""
    return np.any(radius >= 1.0, axis=-1) | np.any(zeta < zeta_min, axis=(-1, -2))
