r"""Monte Carlo campaign: dispersed vehicles and seeds, every control mode, batched.

Run r of a campaign with seed S draws its dispersion from its own generator
``default_rng([S, r, 0x4d43])`` (so run r is the same whatever N, chunking or workers):

* modal frequency omega_j x U(0.7, 1.3) (+-30 %), per mode, the same in both planes
  (an axisymmetric structure), constant over the flight;
* modal damping zeta_j x 2^U(-1, 1) (x0.5 to x2, log-uniform);
* mode slope at the INS sigma_j and deflection at the gimbal f_j, each x U(0.8, 1.2);
* aerodynamic coefficients Cz_alpha, Cx0, Cz_q, Cm_q, Cy_beta, Cy_r, Cn_r, each
  x U(0.8, 1.2);
* INS rate and angle noise x 2^U(-1, 1); the run's noise seed (buffet, INS, turbulence).

The plant flies the dispersed vehicle; the controllers use the nominal one (they do not
know the dispersion).  The estimator's bands cover the flight window's nominal
frequencies widened by the dispersion (``bands_from_table`` over the window, margin
0.30): the default bands (+-15 % of the whole-flight table) cannot hold a +-30 % mode.

Every run flies each control mode with the same dispersion and noise (paired), so the
suppression of mode j, 20 log10(content(mode)/content(none)) of q_T and of delta (pitch,
DESIGN §7 band-pass content after the settle time; q_T from plant truth, q_r - q_b,
:func:`flv_ros.core.metrics.plant_rate`), is a paired difference.  A run is
*stable* when all three hold:

1. bounded: its rigid rates stay below the divergence limit of the offline loop
   (10 rad/s) for the whole run (the criterion of ``simulate``, reported as
   ``bounded_fraction``);
2. no negatively damped bending: for every mode j the damping estimated from the run's
   own q_T over the post-settle window is at least ``DAMPING_MIN`` (0.001).  The estimate
   (:func:`envelope_damping`): z(t), the analytic signal (Hilbert) of the mode-j
   band-passed q_T (the content's filter, around the mean true omega_j), demodulated by
   the true phase phi_j(t) = int omega_j(t) dt (the flight-time drift of omega_j over the
   window, ~2 rad/s for mode 1, would otherwise rotate the lag products below and read as
   damping: measured, a notch run with linearized zeta_1 = -0.005 read +0.0014), on
   [t_settle + 0.5 s, T - 0.5 s] (the trims keep the Hilbert and band-pass edges out), and
   the least-squares lag-tau (``DAMPING_LAG_S`` = 1 s) complex AR(1) coefficient::

       rho = sum_t z(t + tau) conj(z(t)) / sum_t |z(t)|^2,
       zeta_hat = -ln|rho| / (omega_j tau).

   A mode q ~ exp((-zeta omega + i omega_d) t) has |rho| = exp(-zeta omega tau), so
   zeta_hat is the damping of the mode as flown; a buffet-driven stable mode has a complex
   envelope that is an Ornstein-Uhlenbeck process of decay rate zeta omega, whose
   least-squares estimate scatters near the Cramer-Rao spread sqrt(zeta omega / T) / omega.
   It uses every sample of the window (not two windows), and for a growing mode the late,
   large samples dominate, so it is sharp where it matters.  It reads low for stable modes
   (median 0.020 for zeta 0.035, 0.0068 for zeta 0.01: the band-pass's memory adds
   correlation at lag tau) and slightly high for unstable ones (-0.0041 for -0.005); the
   threshold is set on the same processing, so the rates below are the criterion's own.
   Measured on buffet-driven single modes scored like the MC (500 Hz, 30 s, settle 5 s,
   the metric's band-pass; tests/test_montecarlo.py, docs/vibration.md), zeta_hat < 0.001:

   * false alarm, stationary stable mode at 21 rad/s, 2000 runs each (and 4000 of a
     second generator): zeta 0.035: 0 (0 of 4000); zeta 0.015: 1 = 0.05 % (2 of 4000);
     zeta 0.01: 0.65 % (0.4 % of 4000; from rest 0.5 %).  At zeta 0.01 no threshold on
     this 25 s window gives <= 0.1 % together with >= 99 % detection of zeta -0.005 (the
     two distributions overlap at the Cramer-Rao spread), so the stated low reference is
     zeta 0.015, below the controller's damping targets 0.024-0.035;
   * detection, a mode from rest at 20 rad/s, buffet-driven, 30 s, 2000 runs each:
     zeta -0.01: 100 %; zeta -0.005: 99.3 % (the misses are sample paths whose content
     does not grow over the 25 s: the buffet's phase opposes the mode and the last 5 s
     hold 8-23 dB *less* than the first 5 s; no test on this window can flag them);
     with a drift like the MC's (zeta -0.005, 24.6 rad/s +- 0.092 rad/s per s): 99.8 %
     (97.3 % without the demodulation); stable zeta 0.015 with that drift: 0 of 1000.

   On the 1000-run campaign the linearized loops (dispersed plant, nominal controller,
   t = 60/75/90 s; docs/vibration.md) give a ground truth: in runs without servo clamps,
   linearized zeta < -0.005 flagged 112/112, -0.005 ... -0.002 251/259, zeta >= 0.01
   1/1449 (baselines) and 0/2958 (proposed, whose linearized zeta >= 0.015 and
   zeta_hat >= 0.0055 everywhere); |zeta| < ~0.005 cannot be decided in 25 s.
   The previous test, the q_T content of the last ``GROWTH_WINDOW_S`` (10 s) more than
   ``GROWTH_DB`` (+6 dB) above that of the 10 s after settle, is still reported
   (``growing_fraction``, and ``growing_fraction_5s`` with 5 s windows) but no longer fails
   a run: on a stationary stable mode it flags 1.2 % of the runs at zeta 0.035 (3.5 % at
   0.015; the 10 s RMS of a narrow-band process of bandwidth B ~ 2 zeta omega scatters by
   ~1/sqrt(B T), so a two-window ratio is noisy), it reads the build-up of a lightly damped
   mode from rest as growth, and it detects zeta -0.005 in 98.1 % of runs.
3. no sustained servo-limit cycling: in the last ``LATE_S`` (10 s) neither deflection nor
   deflection rate (pitch or yaw) comes within 1 % of its servo limit.

Also reported: the fraction of runs whose servo never hit a limit, per mode the
fraction of runs whose bending content grew by more than 6 dB, the fraction with
zeta_hat < ``DAMPING_MIN`` and the distribution of zeta_hat.  Runs longer than 30 s are
scored for damping in 30 s windows (:func:`segmented_damping`); ``Campaign.joint``: the
joint-box draws and linearised score of :mod:`flv_ros.core.mc_joint`.

The loop is :func:`flv_ros.core.batch.simulate_batch` (validated against ``simulate``);
a chunk of runs (:func:`run_chunk`) is the unit of work.  :func:`run_campaign` sends the
chunks to local worker processes (``concurrent.futures``); :mod:`flv_ros.campaign` sends
them to a Dask cluster and keeps a results store.  Results are assembled in run order, so
a campaign is deterministic for a given seed and independent of the number of workers.
The failure fraction of each design comes with its Clopper-Pearson interval
(:mod:`flv_ros.core.mc_stats`).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace

import numpy as np
from scipy import signal

from flv_ros.core.batch import DEFAULT_MODES, BatchVehicle, simulate_batch
from flv_ros.core.estimator import bands_from_table
from flv_ros.core.mc_joint import (
    JOINT_KEYS,
    JointBox,
    draw_joint,
    factors,
    flight_points,
    joint_scenario,
    linear_damping,
)
from flv_ros.core.metrics import band_pass
from flv_ros.core.scenario import Scenario, load_scenario
from flv_ros.core.vehicle import PLANES, Vehicle, load_vehicle

LATE_S = 10.0  # s: the window at the end of a run checked for servo-limit cycling
LIMIT_FRAC = 0.99  # a deflection or rate within 1 % of the servo limit counts as a hit
GROWTH_DB = 6.0  # bending content growth (last window over the first), reported only
GROWTH_WINDOW_S = 10.0  # s: the two windows compared for growth (module docstring)
DAMPING_MIN = 0.001  # a mode whose estimated damping is below this fails a run
DAMPING_LAG_S = 1.0  # s: lag of the envelope's AR(1) fit (module docstring)
DAMPING_TRIM_S = 0.5  # s: cut at both ends of the post-settle window (edge effects)
SEGMENT_S = 30.0  # s: longer runs are scored for damping in windows of this length
AERO_KEYS = ("Cz_alpha", "Cx0", "Cz_q", "Cm_q", "Cy_beta", "Cy_r", "Cn_r")
MC_TAG = 0x4D43
# per-run result arrays of run_chunk (first axis: run), in the order the store keeps them
RESULT_KEYS = ("stable", "bounded", "limit_late", "clamps", "content", "growth_db",
               "growth_5s_db", "damping", "omega_factor")


@dataclass(frozen=True)
class Dispersion:
    """Ranges of the campaign (module docstring)."""

    omega: float = 0.30
    zeta_log2: float = 1.0
    sigma: float = 0.20
    f: float = 0.20
    aero: float = 0.20
    noise_log2: float = 1.0


@dataclass(frozen=True)
class Campaign:
    n_runs: int = 1000
    seed: int = 1
    duration_s: float = 30.0
    flight_time_start_s: float = 60.0
    modes: tuple[str, ...] = DEFAULT_MODES
    dispersion: Dispersion = field(default_factory=Dispersion)
    band_margin: float = 0.30
    chunk: int = 250  # runs per batch (task): per-tick Python overhead is shared by more runs
    target_failure: float | None = None  # bound on the failure probability (mc_stats)
    joint: JointBox | None = None  # the joint-box dispersions (flv_ros.core.mc_joint)

    def tasks(self) -> list[list[int]]:
        """The runs of each task: consecutive ranges of ``chunk`` runs (fixed by the
        campaign, not by the workers, so a resumed campaign has the same tasks)."""
        return [list(range(i, min(i + self.chunk, self.n_runs)))
                for i in range(0, self.n_runs, self.chunk)]


def draw(seed: int, r: int, d: Dispersion) -> dict:
    """Dispersion factors of run r (module docstring)."""
    g = np.random.default_rng([seed, r, MC_TAG])
    return {
        "omega": g.uniform(1 - d.omega, 1 + d.omega, 3),
        "zeta": 2.0 ** g.uniform(-d.zeta_log2, d.zeta_log2, 3),
        "sigma": g.uniform(1 - d.sigma, 1 + d.sigma, 3),
        "f": g.uniform(1 - d.f, 1 + d.f, 3),
        "aero": {k: g.uniform(1 - d.aero, 1 + d.aero) for k in AERO_KEYS},
        "noise": 2.0 ** g.uniform(-d.noise_log2, d.noise_log2),
        "seed": int(g.integers(0, 2**31 - 1)),
    }


def batch_vehicle(base: Vehicle, draws: Sequence[dict], raw: dict | None = None,
                  joint: Sequence[dict] | None = None) -> BatchVehicle:
    """The runs' dispersed vehicles (``joint``: with the joint-box factors)."""
    R = len(draws)
    rigid = {k: np.array([dr["aero"][k] for dr in draws]) for k in AERO_KEYS}
    modes = {p: {k: np.array([dr[k] for dr in draws]) for k in ("omega", "zeta", "sigma", "f")}
             for p in PLANES}
    if joint is None:
        return BatchVehicle(base, R, rigid_scale=rigid, mode_scale=modes, raw=raw)
    f = factors(joint)
    rigid["x_ac"] = f[:, 2]
    return BatchVehicle(base, R, rigid_scale=rigid, mode_scale=modes, raw=raw,
                        servo_scale=f[:, 0], extra_delay_s=f[:, 1])


def run_scenario(base: Scenario, dr: dict, joint: dict | None = None) -> Scenario:
    """The run's scenario: its noise seed and sensor noise (``joint``: and buffet level)."""
    s = base.sensor
    sensor = replace(s, rate_noise_rad_s=s.rate_noise_rad_s * dr["noise"],
                     angle_noise_rad=s.angle_noise_rad * dr["noise"])
    sc = base.with_overrides(seed=dr["seed"], sensor=sensor)
    return sc if joint is None else joint_scenario(sc, joint)


def campaign_scenario(c: Campaign, vehicle: Vehicle, scenario_path: str | None = None
                      ) -> Scenario:
    """The campaign's base scenario: ``scenario_path`` (None: the packaged one) over the
    campaign's flight-time window."""
    sc = load_scenario(scenario_path, vehicle=vehicle)
    return sc.with_overrides(duration_s=c.duration_s, flight_time_start_s=c.flight_time_start_s,
                             name=f"mc-{c.flight_time_start_s:g}s-{c.duration_s:g}s")


def window_bands(vehicle: Vehicle, t0: float, t1: float, margin: float) -> list:
    """Bands over the window's nominal frequencies, widened by ``margin`` (per plane)."""
    ts = [t0] + [float(t) for t in vehicle.times if t0 < t < t1] + [t1]
    out = []
    for p in PLANES:
        table = np.array([vehicle.at(t).plane(p).omega for t in ts])
        out.append(bands_from_table(np.array(ts), table, margin=margin))
    return out


def run_chunk(c: Campaign, runs: Sequence[int], vehicle_path: str | None = None,
              progress: Callable[[float], None] | None = None,
              scenario_path: str | None = None) -> dict:
    """Simulate runs ``runs`` of the campaign; per-run metrics (module docstring)."""
    vehicle = load_vehicle(vehicle_path)
    draws = [draw(c.seed, r, c.dispersion) for r in runs]
    base = campaign_scenario(c, vehicle, scenario_path)
    joint = (None if c.joint is None else
             [draw_joint(c.seed, r, c.joint, base.rate_hz) for r in runs])
    scs = [run_scenario(base, dr, None if joint is None else joint[i])
           for i, dr in enumerate(draws)]
    t1 = c.flight_time_start_s + c.duration_s
    bands = window_bands(vehicle, c.flight_time_start_s, t1, c.band_margin)
    bv = batch_vehicle(vehicle, draws, joint=joint)
    res = simulate_batch(bv, vehicle, scs, modes=c.modes, bands=bands, progress=progress)
    R, M = len(runs), len(c.modes)
    fs = res.rate_hz
    n = res.rate_truth.shape[2]
    start = int(round(base.settle_s * fs))
    w5 = int(round(5.0 * fs))
    content = np.full((R, M, 2, 3), np.nan)  # [run, mode, (q_T, delta), bending mode]
    growth = np.full((R, M, 3), np.nan)
    growth5 = np.full((R, M, 3), np.nan)
    damping = np.full((R, M, 3), np.nan)
    wg = int(round(GROWTH_WINDOW_S * fs))
    late = slice(max(start, n - int(round(LATE_S * fs))), n)
    srv = vehicle.servo
    d_late = res.delta[:, :, late, :]
    limit_late = ((np.max(np.abs(d_late), axis=(2, 3)) >= LIMIT_FRAC * srv.max_deflection_rad)
                  | (np.max(np.abs(np.diff(d_late, axis=2)), axis=(2, 3)) * fs
                     >= LIMIT_FRAC * srv.max_rate_rad_s))
    for r in range(R):
        ok = res.stable[r]
        if not np.any(ok):
            continue
        om = res.truth_omega(r, n)[:, 0, :]
        # plant-truth q_T (DESIGN §7) and delta of every bounded mode, pitch: one filter per band
        x = np.stack([res.rate_truth[r, ok, :, 0], res.delta[r, ok, :, 0]], axis=1)
        y = band_passed(x, om, fs=fs, start_index=start)  # (3, modes, 2, n)
        content[r, ok] = np.moveaxis(_rms(y[..., start:]), 0, -1)
        yq = y[:, :, 0]  # (3, modes, n)
        growth[r, ok] = window_growth_db(yq, start, wg).T
        growth5[r, ok] = window_growth_db(yq, start, w5).T
        if n <= int(round(SEGMENT_S * fs)):
            means = np.mean(om[start:], axis=0)
            damping[r, ok] = envelope_damping(yq, means[:, None], start=start, fs=fs,
                                              omega_true=om.T[:, None, :]).T
        else:
            damping[r, ok] = segmented_damping(x[:, 0], om, start=start, fs=fs).T
    negative = np.any(damping < DAMPING_MIN, axis=2)
    strict = res.stable & ~negative & ~limit_late
    out = {"runs": list(runs), "stable": strict, "bounded": res.stable,
           "limit_late": limit_late, "clamps": res.servo_clamps,
           "content": content, "growth_db": growth, "growth_5s_db": growth5,
           "damping": damping, "omega_factor": np.array([dr["omega"] for dr in draws])}
    if joint is not None:
        zeta, radius = linear_damping(bv, vehicle, c.modes,
                                      flight_points(vehicle, c.flight_time_start_s, t1),
                                      rate_hz=fs)
        out.update(lin_damping=zeta, lin_radius=radius, joint_factors=factors(joint))
    return out


def segments(n: int, start: int, seg: int) -> list[int]:
    """First samples of the windows of ``seg`` samples that tile ``[start, n)`` after a
    pre-roll of ``start`` samples each: 0, seg - start, ..., the last ending at n."""
    step = seg - start
    firsts = list(range(0, n - seg + 1, step))
    if firsts[-1] + seg < n:
        firsts.append(n - seg)
    return firsts


def segmented_damping(q: np.ndarray, om: np.ndarray, *, start: int, fs: float
                      ) -> np.ndarray:
    """zeta_hat (3, modes) of a run longer than ``SEGMENT_S``: the smallest over windows
    of ``SEGMENT_S`` (:func:`segments`), each scored as one Monte Carlo run of that
    length (band-pass around the window's mean true omega_j, the first ``start``
    samples its settle time), so the band follows the flight's frequency drift.
    ``q`` (modes, n) is the plant-truth pitch q_T, ``om`` (n, 3) the true omega."""
    seg = int(round(SEGMENT_S * fs))
    out = np.full((3, q.shape[0]), np.nan)
    for a in segments(q.shape[-1], start, seg):
        o = om[a:a + seg]
        y = band_passed(q[:, a:a + seg], o, fs=fs, start_index=start)  # (3, modes, seg)
        means = np.mean(o[start:], axis=0)
        z = envelope_damping(y, means[:, None], start=start, fs=fs, omega_true=o.T[:, None, :])
        out = np.fmin(out, z)
    return out


def band_passed(x: np.ndarray, omega_true: np.ndarray, *, fs: float, start_index: int
                ) -> np.ndarray:
    """(3, ..., n): x (..., n) band-passed around each mode's mean true frequency from
    ``start_index``, the filter of :func:`flv_ros.core.metrics.band_rms` (so the RMS of
    ``[..., start:]`` is ``bending_content``); one filtering serves the content and both
    growth windows, one filter design per band serves all the signals."""
    means = np.mean(omega_true[start_index:], axis=0)
    return np.stack([band_pass(x, fs=fs, omega=float(w)) for w in means])


def window_growth_db(y: np.ndarray, start: int, n_win: int) -> np.ndarray:
    """Growth of band-passed ``y`` (..., n): 20 log10 of the RMS of the last ``n_win``
    samples over that of the ``n_win`` samples from ``start`` (module docstring)."""
    n = y.shape[-1]
    early = _rms(y[..., start:min(n, start + n_win)])
    last = _rms(y[..., max(start, n - n_win):])
    return 20.0 * np.log10(last / early)


def envelope_damping(y: np.ndarray, omega: np.ndarray | float, *, start: int, fs: float,
                     omega_true: np.ndarray | None = None, lag_s: float = DAMPING_LAG_S,
                     trim_s: float = DAMPING_TRIM_S) -> np.ndarray:
    """zeta_hat (...) of band-passed ``y`` (..., n) around ``omega`` (rad/s, broadcast
    against ``y.shape[:-1]``) from sample ``start`` on: -ln|rho(tau)| / (omega tau), rho
    the least-squares lag-tau AR(1) coefficient of the analytic signal demodulated by the
    true phase phi(t) = int omega_true dt (``omega_true`` (..., n) broadcast against
    ``y``; None: a constant frequency, which leaves |rho| unchanged) (module docstring)."""
    z = signal.hilbert(np.asarray(y, dtype=float)[..., start:], axis=-1)
    if omega_true is not None:
        phi = np.cumsum(np.asarray(omega_true, dtype=float), axis=-1)[..., start:] / fs
        z = z * np.exp(-1j * phi)
    tr = int(round(trim_s * fs))
    if tr:
        z = z[..., tr:z.shape[-1] - tr]
    m = int(round(lag_s * fs))
    num = np.sum(z[..., m:] * np.conj(z[..., :-m]), axis=-1)
    den = np.sum(np.abs(z[..., :-m]) ** 2, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return -np.log(np.abs(num) / den) / (lag_s * np.asarray(omega, dtype=float))


def _rms(y: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(y * y, axis=-1))


def _worker(args) -> dict:
    c, runs, path, spath = args
    return run_chunk(c, runs, path, scenario_path=spath)


def run_campaign(c: Campaign, *, workers: int = 1, vehicle_path: str | None = None,
                 progress: Callable[[int, int], None] | None = None,
                 scenario_path: str | None = None) -> dict:
    """All chunks (in worker processes when ``workers`` > 1), assembled in run order."""
    chunks = c.tasks()
    parts: list[dict] = []
    done = 0
    if workers <= 1:
        for ch in chunks:
            parts.append(run_chunk(c, ch, vehicle_path, scenario_path=scenario_path))
            done += len(ch)
            if progress:
                progress(done, c.n_runs)
    else:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
        with ProcessPoolExecutor(max_workers=workers) as ex:
            for part in ex.map(_worker, [(c, ch, vehicle_path, scenario_path) for ch in chunks]):
                parts.append(part)
                done += len(part["runs"])
                if progress:
                    progress(done, c.n_runs)
    return concat_parts(parts)


def result_keys(part: dict) -> tuple[str, ...]:
    """The result arrays of a chunk: :data:`RESULT_KEYS`, then the joint box's if present
    (:data:`flv_ros.core.mc_joint.JOINT_KEYS`)."""
    return RESULT_KEYS + tuple(k for k in JOINT_KEYS if k in part)


def concat_parts(parts: Sequence[dict]) -> dict:
    """Chunk results joined in the order given (``runs``: the run indices)."""
    cat = {k: np.concatenate([p[k] for p in parts]) for k in result_keys(parts[0])}
    cat["runs"] = [int(r) for p in parts for r in p["runs"]]
    return cat
