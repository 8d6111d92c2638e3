r"""Batched closed loop: many runs (dispersed plants, seeds) and control modes at once.

The same tick as :func:`flv_ros.core.closed_loop.simulate` (plant -> INS -> estimator ->
controller -> plant), composed of the vectorised kernels of
:mod:`~flv_ros.core.batch.vehicle` (plant), :mod:`~flv_ros.core.batch.kernels` (noise,
INS, wind, notches, proposed) and :mod:`~flv_ros.core.batch.estimator`, every state an
array over (run r, mode m, plane p).  What is per run and what is shared:

* plant: per run (:class:`~flv_ros.core.batch.vehicle.BatchVehicle`), refreshed every
  ``model_update_s`` for all runs;
* noise: per run, the scalar loop's generators, so a run sees the noise ``simulate()``
  sees;
* controller: the nominal model (the controller does not know the dispersion): rigid
  gains, fixed-notch centres and the proposed mode's model are shared, everything driven
  by omega_hat is per run;
* estimator: the short-window estimator (step 3b, cancellation, fast path off;
  conservative for the control); amplitudes are not computed.

Not supported (raise): plant/INS faults, INS latency, a fractional transport delay.
A run whose rigid rate exceeds :data:`~flv_ros.core.closed_loop.DIVERGED_RATE` is marked
unstable at that tick and frozen (state zeroed) so it cannot overflow; the others are
unaffected.  Equality with the scalar loop holds to rounding: tests/test_batch.py.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from flv_ros.core.autopilot import design_gains
from flv_ros.core.batch.designs import ClassicalKernel, RobustKernel, oracle_estimate
from flv_ros.core.batch.estimator import BatchEstimator
from flv_ros.core.batch.kernels import (
    AdaptiveCentresKernel,
    InsKernel,
    NoiseBlocks,
    NotchKernel,
    ProposedKernel,
    WindKernel,
)
from flv_ros.core.batch.vehicle import BatchPlant, BatchVehicle
from flv_ros.core.closed_loop import DIVERGED_RATE
from flv_ros.core.designs.oracle import ORACLE_DESIGN, ORACLE_TRACKER
from flv_ros.core.estimator import Band
from flv_ros.core.filters import notch_coefficients
from flv_ros.core.notch import ADAPTIVE_NOTCH, FIXED_NOTCH
from flv_ros.core.scenario import Scenario
from flv_ros.core.subband.tracker import DEFAULT_TRACKER
from flv_ros.core.vehicle import PLANES, Servo, Vehicle
from flv_ros.core.vibration import DEFAULT_DESIGN, ModelArrays, ProposedDesign

DEFAULT_MODES = ("none", "notch", "adaptive-notch", "proposed")  # a campaign's default
MODES = DEFAULT_MODES + ("oracle", "classical", "robust")
ESTIMATOR_MODES = ("adaptive-notch", "proposed")
# the control's tuning and the estimator's tracker of each proposed-family mode
PROPOSED_MODES = {"proposed": (DEFAULT_DESIGN, DEFAULT_TRACKER),
                  "oracle": (ORACLE_DESIGN, ORACLE_TRACKER)}
FILTER_MODES = {"classical": ClassicalKernel, "robust": RobustKernel}


@dataclass
class BatchResult:
    """Recorded series, index [r, m, k(, plane)] (pitch and yaw)."""

    modes: tuple[str, ...]
    rate_hz: float
    rate_truth: np.ndarray  # (R, M, n, 2) plant-truth q_T = q_r - q_b (the scored rate)
    ins_rate: np.ndarray | None  # (R, M, n, 2) measured INS rate, if recorded
    delta: np.ndarray  # (R, M, n, 2)
    omega_true: np.ndarray  # (R, n_blocks, 2, 3) truth at each refresh (block-constant)
    omega_hat: np.ndarray | None  # (R, M, n, 2, 3) the sub-band estimate, if recorded
    lock: np.ndarray | None
    rigid: np.ndarray | None  # (R, M, n, 2, 3) if recorded
    stable: np.ndarray  # (R, M) bool
    diverged_at: np.ndarray  # (R, M) tick or -1
    servo_clamps: np.ndarray  # (R, M)
    update_every: int

    def truth_omega(self, r: int, n: int) -> np.ndarray:
        """(n, 2, 3) true modal frequencies per tick of run r."""
        idx = np.minimum(np.arange(n) // self.update_every, self.omega_true.shape[1] - 1)
        return self.omega_true[r, idx]


def _check(bv: BatchVehicle, scenarios: Sequence[Scenario], rate: float, dt: float) -> int:
    """Validate what the batch supports; the transport delay in whole ticks."""
    sc0 = scenarios[0]
    if len(scenarios) != bv.n:
        raise ValueError("one scenario per run")
    for sc in scenarios:
        if sc.faults:
            raise NotImplementedError("faults are not batched")
        if sc.sensor.latency_samples:
            raise NotImplementedError("INS latency is not batched")
        if (sc.rate_hz, sc.flight_time_start_s, sc.frozen_time, sc.model_update_s,
                sc.turbulence_tau_s) != (sc0.rate_hz, sc0.flight_time_start_s, sc0.frozen_time,
                                         sc0.model_update_s, sc0.turbulence_tau_s):
            raise ValueError("scenarios differ in a shared field")
    ticks = bv.base.servo.delay_s * rate
    nd = int(np.floor(ticks + 1e-9))
    if (ticks - nd) * dt > 1e-12:
        raise NotImplementedError("fractional transport delay is not batched")
    return nd


@dataclass
class _Schedule:
    """The controller's (nominal) model at the last update: rigid gains per plane, the
    nominal frequencies (2, 3) and the fixed notches' coefficients."""

    k_theta: np.ndarray
    k_q: np.ndarray
    nominal: np.ndarray
    fixed_notch: tuple


def _schedule(model: Vehicle, t_f: float, dt: float, servo: Servo,
              proposed: Sequence[ProposedKernel], filtered: Sequence) -> _Schedule:
    st = model.at(t_f)
    models = [st.plane(p) for p in PLANES]
    gains = [design_gains(m, st.servo, crossover_rad_s=model.crossover_rad_s,
                          phase_margin_deg=model.phase_margin_deg) for m in models]
    nom = np.array([m.omega for m in models])  # (2, 3)
    for kern in proposed:
        kern.state.set_model(servo, ModelArrays.of(models, gains))
        kern.tracker.set_nominal(nom)
    for kern in filtered:
        kern.update_model(st, gains)
    return _Schedule(np.array([g.k_theta for g in gains]), np.array([g.k_q for g in gains]),
                     nom, notch_coefficients(nom, FIXED_NOTCH.zeta_z, FIXED_NOTCH.zeta_p, dt))


def simulate_batch(
    bv: BatchVehicle, model: Vehicle, scenarios: Sequence[Scenario], *,
    modes: Sequence[str] = DEFAULT_MODES, bands: Sequence[Sequence[Band]] | None = None,
    duration: float | None = None, record_full: bool = False, substeps: int = 2,
    design: ProposedDesign = DEFAULT_DESIGN, progress: Callable[[float], None] | None = None,
) -> BatchResult:
    """Run R runs (plant ``bv``, per-run ``scenarios``) for each of ``modes`` at once.

    ``model`` is the controller's (nominal) vehicle; ``bands`` the estimator bands per plane
    (needed by adaptive-notch / proposed).  Scenarios must share rate, window, program,
    gusts, turbulence time constant and model update; seeds, sensor noise, modal excitation
    and turbulence level may differ per run.
    """
    modes = tuple(modes)
    for m in modes:
        if m not in MODES:
            raise ValueError(f"unknown mode {m!r}")
    R, M = bv.n, len(modes)
    sc0 = scenarios[0] if scenarios else None
    if sc0 is None:
        raise ValueError("one scenario per run")
    rate = sc0.rate_hz
    dt = 1.0 / rate
    nd = _check(bv, scenarios, rate, dt)
    n = int(round((duration or sc0.duration_s) * rate))
    update_every = max(1, int(round(sc0.model_update_s * rate)))
    est_modes = [m for m in modes if m in ESTIMATOR_MODES]
    if est_modes and bands is None:
        raise ValueError("bands needed for the estimator-driven modes")

    noise = NoiseBlocks([sc.seed for sc in scenarios],
                        np.array([np.tile(sc.modal_excitation, 2) for sc in scenarios]))
    has_buffet = np.array([bool(np.any(sc.modal_excitation > 0.0)) for sc in scenarios])
    ins = InsKernel.of(scenarios)
    wind = WindKernel(sc0, np.array([sc.turbulence_rad for sc in scenarios]), dt)
    plant = BatchPlant(bv.base.servo, (R, M), dt, substeps, nd, bv.extra_delay_ticks(dt))
    est = {m: BatchEstimator(bands, rate, R, n * dt) for m in est_modes}
    notches = {m: NotchKernel((R, 2)) for m in ("notch", "adaptive-notch") if m in modes}
    centres = AdaptiveCentresKernel((R, 2))
    proposed = {m: ProposedKernel(design if m == "proposed" else d, tr, dt,
                                  model.crossover_rad_s, (R, 2))
                for m, (d, tr) in PROPOSED_MODES.items() if m in modes}
    filtered = {m: k(model, rate, R) for m, k in FILTER_MODES.items() if m in modes}

    stable = np.ones((R, M), dtype=bool)
    diverged_at = np.full((R, M), -1)
    clamps = np.zeros((R, M), dtype=np.int64)
    rate_truth = np.empty((R, M, n, 2))
    ins_rate = np.empty((R, M, n, 2)) if record_full else None
    delta_rec = np.empty((R, M, n, 2))
    n_blocks = (n - 1) // update_every + 1
    omega_true = np.empty((R, n_blocks + 1, 2, 3))
    rec_hat = np.empty((R, M, n, 2, 3)) if record_full and est_modes else None
    rec_lock = np.zeros((R, M, n, 2, 3), dtype=bool) if record_full and est_modes else None
    rec_rigid = np.empty((R, M, n, 2, 3)) if record_full else None

    plant.refresh(bv, sc0.flight_time(0.0))
    omega_true[:, 0] = plant.omega
    sched: _Schedule | None = None
    every = max(1, n // 100)
    for k in range(n):
        if k % update_every == 0:
            sched = _schedule(model, sc0.flight_time(k * dt), dt, bv.base.servo,
                              list(proposed.values()), list(filtered.values()))
        bi = noise.at(k)
        x = plant.x
        q_t, y_rate, y_angle = ins.measure(x, plant.sigma, noise.ins[bi])
        rate_truth[:, :, k] = q_t
        if ins_rate is not None:
            ins_rate[:, :, k] = y_rate
        delta_rec[:, :, k] = x[..., 9]
        if rec_rigid is not None:
            rec_rigid[:, :, k] = x[..., 0:3]
        theta_c = np.asarray(sc0.attitude_command(k * dt))
        kth, kq = sched.k_theta, sched.k_q
        u = np.empty((R, M, 2))
        for i, m in enumerate(modes):
            rate_i, ang_i = y_rate[:, i], y_angle[:, i]
            if m in est:
                e = est[m]
                e.update(rate_i)
                w_hat, lock = e.outputs()
                if rec_hat is not None:
                    rec_hat[:, i, k] = w_hat
                    rec_lock[:, i, k] = lock
            if m == "none":
                u[:, i] = (kth + 0.0) * (theta_c - ang_i) - (kq + 0.0) * rate_i + 0.0
            elif m == "notch":
                rf, af = notches[m].step(sched.fixed_notch, rate_i, ang_i)
                u[:, i] = (kth + 0.0) * (theta_c - af) - (kq + 0.0) * rf + 0.0
            elif m == "adaptive-notch":
                cen = centres.centres(sched.nominal, w_hat, lock)
                coef = notch_coefficients(cen, ADAPTIVE_NOTCH.zeta_z, ADAPTIVE_NOTCH.zeta_p, dt)
                rf, af = notches[m].step(coef, rate_i, ang_i)
                u[:, i] = (kth + 0.0) * (theta_c - af) - (kq + 0.0) * rf + 0.0
            elif m in filtered:
                f = filtered[m]
                rf, af = f.feedback(rate_i, ang_i, theta_c)
                u[:, i] = (kth + f.dk_theta) * (theta_c - af) - (kq + f.dk_q) * rf + 0.0
            else:  # proposed, oracle
                w, lk, snr = (oracle_estimate(plant.omega) if m == "oracle"
                              else (w_hat, lock, e.snr_db()))
                comp, dkt, dkq = proposed[m].step(rate_i, w, lk, snr)
                u[:, i] = (kth + dkt) * (theta_c - ang_i) - (kq + dkq) * rate_i + comp
        # --- divergence (as simulate: on the truth of tick k)
        bad = ~((np.abs(x[..., 0, 1]) < DIVERGED_RATE) & (np.abs(x[..., 1, 1]) < DIVERGED_RATE))
        newly = bad & stable
        if np.any(newly):
            diverged_at[newly] = k
            stable &= ~newly
        # --- plant step
        buffet = np.where(has_buffet[:, None], noise.buffet[bi], 0.0)
        clamps += plant.step(u, wind.wind(k), buffet)
        if np.any(~stable):
            plant.xv[~stable] = 0.0
        wind.advance(noise.turb[bi])
        if (k + 1) % update_every == 0 and not sc0.frozen_time:
            plant.refresh(bv, sc0.flight_time((k + 1) * dt))
            omega_true[:, (k + 1) // update_every] = plant.omega
        elif (k + 1) % update_every == 0:
            omega_true[:, (k + 1) // update_every] = omega_true[:, k // update_every]
        if progress is not None and k % every == 0:
            progress(k / n)
    return BatchResult(
        modes=modes, rate_hz=rate, rate_truth=rate_truth, ins_rate=ins_rate, delta=delta_rec,
        omega_true=omega_true, omega_hat=rec_hat, lock=rec_lock, rigid=rec_rigid,
        stable=stable, diverged_at=diverged_at, servo_clamps=clamps,
        update_every=update_every,
    )
