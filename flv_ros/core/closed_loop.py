"""Offline closed loop: plant -> INS -> (estimator) -> controller -> plant, no ROS.

Tick k (t_k = k / rate_hz), the same order as the node graph in lockstep::

    truth_k = plant state;  y_k = INS(truth_k) (None in a dropout)
    est_k = estimation stage(y_k, k);  u_k = controller(y_k, est_k, k)
    plant advances to k+1 under u_k

The estimator runs when the vibration-control mode needs it or when asked.  Faults of
the scenario (:mod:`flv_ros.core.faults`) act in the plant and the INS; the estimation
stage and the controller guard their input (:mod:`flv_ros.core.input_guard`).  In the
recorded series a sample the INS did not deliver is NaN.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from flv_ros.core.controller import Controller, acts_at_frequencies
from flv_ros.core.errors import UnstableRunError
from flv_ros.core.estimation import EstimationStage, subband_estimators
from flv_ros.core.ins import Ins
from flv_ros.core.metrics import plant_rate
from flv_ros.core.plant import I_DELTA, I_G, I_GDOT, I_Q, NX, Plant
from flv_ros.core.scenario import Scenario
from flv_ros.core.vehicle import Vehicle

DIVERGED_RATE = 10.0  # rad/s: a rigid rate beyond this is a lost vehicle


@dataclass
class SimResult:
    """Time series of one run; index [k, plane(, mode)], plane 0 = pitch, 1 = yaw."""

    mode: str
    rate_hz: float
    t: np.ndarray
    flight_time: np.ndarray
    rigid: np.ndarray  # (n, 2, 3): alpha, q_r, theta_r
    g: np.ndarray  # (n, 2, 3)
    g_dot: np.ndarray  # (n, 2, 3)
    delta: np.ndarray  # (n, 2) actual deflection
    command: np.ndarray  # (n, 2) controller output
    theta_cmd: np.ndarray  # (n, 2)
    ins_rate: np.ndarray  # (n, 2) measured q_T (noise, bias, ...; NaN: not delivered)
    ins_angle: np.ndarray  # (n, 2) theta_T
    q_b: np.ndarray  # (n, 2) bending rate
    truth_omega: np.ndarray  # (n, 2, 3)
    omega_hat: np.ndarray | None = None  # (n, 2, 3) the estimator's (tracked) frequency
    omega_subband: np.ndarray | None = None  # (n, 2, 3) the sub-band estimate under it
    acquired: np.ndarray | None = None  # (n, 2, 3) the tracker's acquired flags
    amplitude: np.ndarray | None = None
    lock: np.ndarray | None = None
    # (n, 2, 3) frequency the vibration control acts at (proposed), NaN where a part is off
    omega_used: np.ndarray | None = None
    stable: bool = True
    counters: dict = field(default_factory=dict)

    @property
    def q_r(self) -> np.ndarray:
        return self.rigid[:, :, 1]

    @property
    def q_T(self) -> np.ndarray:
        """(n, 2) plant-truth q_T = q_r - q_b, the rate the metrics score (DESIGN §7)."""
        return plant_rate(self.q_r, self.q_b)


def make_estimators(vehicle: Vehicle, rate_hz: float) -> list:
    """One sub-band estimator per plane, bands from the vehicle's modal table."""
    return subband_estimators(vehicle, rate_hz)


def simulate(
    vehicle: Vehicle,
    scenario: Scenario,
    *,
    mode: str = "none",
    duration: float | None = None,
    with_estimator: bool | None = None,
    progress: Callable[[float], None] | None = None,
    plant_vehicle: Vehicle | None = None,
    estimators: list | None = None,
) -> SimResult:
    """Run the offline closed loop for ``duration`` s (default: the scenario's).

    ``plant_vehicle``: the plant's vehicle when it is not the controller's ``vehicle`` (a
    dispersed run); ``estimators``: the two planes' estimators when not the default ones
    (both for a campaign replay, :mod:`flv_ros.core.mc_replay`)."""
    rate = scenario.rate_hz
    n = int(round((duration or scenario.duration_s) * rate))
    plant = Plant(vehicle if plant_vehicle is None else plant_vehicle, scenario)
    ins = Ins(scenario.sensor, seed=scenario.seed, faults=scenario.faults)
    ctrl = Controller(vehicle, scenario, mode=mode, plant_vehicle=plant_vehicle)
    use_est = ctrl.needs_estimator if with_estimator is None else with_estimator
    stage = None
    if use_est:
        stage = EstimationStage(vehicle, scenario, rate, estimators)

    # recorded into preallocated arrays, a whole row per tick; the named series are sliced
    # out afterwards.  The plant state is read as the snapshot of each tick, the INS takes
    # it as floats (the same arithmetic as Ins.measure on a truth, which the graph uses).
    states = np.empty((n, 2 * NX))  # plant state: alpha, q, theta, g, g', delta, delta'
    meas = np.empty((n, 4))  # INS rate (2) and angle (2); NaN when not delivered
    command = np.empty((n, 2))
    if use_est:
        omega_hat = np.empty((n, 2, 3))
        omega_sb = np.empty((n, 2, 3))
        amp = np.empty((n, 2, 3))
        lock = np.empty((n, 2, 3), dtype=bool)
        acquired = np.empty((n, 2, 3), dtype=bool)
    vib = ctrl.vibration
    records_used = acts_at_frequencies(mode)
    if records_used:
        omega_used = np.full((n, 2, 3), np.nan)
    # the model (true omega, sigma) changes only at a refresh: kept per change, filled in
    modal_changes: list[tuple[int, np.ndarray]] = []
    modal_now = None
    nan4 = (np.nan,) * 4
    stable = True
    every = max(1, n // 100)
    for k in range(n):
        if plant.modal_view is not modal_now:
            modal_now = plant.modal_view
            modal_changes.append((k, modal_now))
        x = plant.state_list
        y = ins.measure_state(k, plant.t, x, plant.sigma_list)
        est = None
        if use_est:
            est = stage.update(y, k=k)
            for p in (0, 1):
                omega_hat[k, p] = est[p].omega_hat
                omega_sb[k, p] = est[p].omega_subband
                amp[k, p] = est[p].amplitude
                lock[k, p] = est[p].lock
                acquired[k, p] = est[p].acquired
        u = ctrl.command(y, est, k=k)
        if records_used:
            omega_used[k, 0] = vib.frequency_in_use(0)
            omega_used[k, 1] = vib.frequency_in_use(1)
        states[k] = plant.snapshot
        meas[k] = nan4 if y is None else y.floats()
        command[k] = u
        if not (abs(x[I_Q]) < DIVERGED_RATE and abs(x[NX + I_Q]) < DIVERGED_RATE):
            stable = False
            n = k + 1
            break
        plant.advance(u)
        if progress is not None and k % every == 0:
            progress(k / max(n, 1))
    states = states.reshape(-1, 2, NX)
    modal = np.empty((n, 2, 2, 3))
    for i, (k0, m) in enumerate(modal_changes):
        k1 = modal_changes[i + 1][0] if i + 1 < len(modal_changes) else n
        modal[k0:k1] = m
    sl = slice(0, n)
    states = states[sl]
    t = np.arange(n) / rate
    g_dot = states[:, :, I_GDOT]
    result = SimResult(
        mode=mode, rate_hz=rate, t=t,
        flight_time=scenario.flight_times(t),
        rigid=states[:, :, 0:3], g=states[:, :, I_G], g_dot=g_dot,
        delta=states[:, :, I_DELTA], command=command[sl],
        theta_cmd=scenario.attitude_commands(t),
        ins_rate=meas[sl, 0:2], ins_angle=meas[sl, 2:4],
        q_b=np.einsum("npj,npj->np", modal[:, :, 1, :], g_dot),
        truth_omega=modal[:, :, 0, :], stable=stable,
        counters={
            "command_clamps": plant.command_clamps,
            "servo_clamps": plant.servo_clamps,
            "controller_rejected": dict(ctrl.guard.rejected),
            "controller_degraded_ticks": ctrl.stale_ticks,
            "estimator_rejected": stage.counters if stage is not None else {},
        },
    )
    if use_est:
        result.omega_hat, result.amplitude, result.lock = omega_hat[sl], amp[sl], lock[sl]
        result.omega_subband, result.acquired = omega_sb[sl], acquired[sl]
    if records_used:
        result.omega_used = omega_used[sl]
    if not np.all(np.isfinite(result.rigid)):
        raise UnstableRunError("simulation produced non-finite states")
    return result
