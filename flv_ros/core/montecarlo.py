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
2. no growing bending: for every mode the q_T bending content of the last
   ``GROWTH_WINDOW_S`` (10 s) is at most ``GROWTH_DB`` (+6 dB) above that of the 10 s
   after the settle time.  (Windows of 5 s, the first version, flag stable modes: a mode
   damped to zeta ~ 0.05 under random buffet has zeta omega T ~ 4 in 5 s at 17 rad/s, and
   its 5 s content fluctuates by more than 6 dB in a few % of runs although it stays
   3-10x below ``none``'s; measured on the 1000-run campaign.  The 5 s figure is still
   reported, ``growing_fraction_5s``.)  This test has a false-alarm rate of its own: on a
   perfectly stable, stationary buffet-driven mode near 21 rad/s it flags ~1 % of the
   runs (the window RMS ratio has a spread of ~2.7 dB, set by the band-pass bandwidth and
   the window; tests/test_montecarlo.py), so a 1000-run campaign of any controller that
   leaves a buffet-driven residual is expected to show a few flagged runs.
3. no sustained servo-limit cycling: in the last ``LATE_S`` (10 s) neither deflection nor
   deflection rate (pitch or yaw) comes within 1 % of its servo limit.

Also reported: the fraction of runs whose servo never hit a limit, and per mode the
fraction of runs whose bending content grew by more than 6 dB.

The loop is :func:`flv_ros.core.batch.simulate_batch` (validated against ``simulate``);
chunks of runs go to worker processes (``concurrent.futures``), results are assembled
in run order, so a campaign is deterministic for a given seed and independent of the
number of workers.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace

import numpy as np

from flv_ros.core.batch import MODES, BatchVehicle, simulate_batch
from flv_ros.core.estimator import bands_from_table
from flv_ros.core.metrics import band_pass
from flv_ros.core.scenario import Scenario, load_scenario
from flv_ros.core.vehicle import PLANES, Vehicle, load_vehicle

LATE_S = 10.0  # s: the window at the end of a run checked for servo-limit cycling
LIMIT_FRAC = 0.99  # a deflection or rate within 1 % of the servo limit counts as a hit
GROWTH_DB = 6.0  # bending content growth (last window over the first) that fails a run
GROWTH_WINDOW_S = 10.0  # s: the two windows compared for growth (module docstring)
AERO_KEYS = ("Cz_alpha", "Cx0", "Cz_q", "Cm_q", "Cy_beta", "Cy_r", "Cn_r")
MC_TAG = 0x4D43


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
    modes: tuple[str, ...] = MODES
    dispersion: Dispersion = field(default_factory=Dispersion)
    band_margin: float = 0.30
    chunk: int = 250  # runs per batch: per-tick Python overhead is shared by more runs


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


def batch_vehicle(base: Vehicle, draws: Sequence[dict], raw: dict | None = None) -> BatchVehicle:
    R = len(draws)
    rigid = {k: np.array([dr["aero"][k] for dr in draws]) for k in AERO_KEYS}
    modes = {p: {k: np.array([dr[k] for dr in draws]) for k in ("omega", "zeta", "sigma", "f")}
             for p in PLANES}
    return BatchVehicle(base, R, rigid_scale=rigid, mode_scale=modes, raw=raw)


def run_scenario(base: Scenario, dr: dict) -> Scenario:
    s = base.sensor
    sensor = replace(s, rate_noise_rad_s=s.rate_noise_rad_s * dr["noise"],
                     angle_noise_rad=s.angle_noise_rad * dr["noise"])
    return base.with_overrides(seed=dr["seed"], sensor=sensor)


def campaign_scenario(c: Campaign, vehicle: Vehicle) -> Scenario:
    sc = load_scenario(vehicle=vehicle)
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
              progress: Callable[[float], None] | None = None) -> dict:
    """Simulate runs ``runs`` of the campaign; per-run metrics (module docstring)."""
    vehicle = load_vehicle(vehicle_path)
    draws = [draw(c.seed, r, c.dispersion) for r in runs]
    base = campaign_scenario(c, vehicle)
    scs = [run_scenario(base, dr) for dr in draws]
    bands = window_bands(vehicle, c.flight_time_start_s,
                         c.flight_time_start_s + c.duration_s, c.band_margin)
    res = simulate_batch(batch_vehicle(vehicle, draws), vehicle, scs, modes=c.modes,
                         bands=bands, progress=progress)
    R, M = len(runs), len(c.modes)
    fs = res.rate_hz
    n = res.rate_truth.shape[2]
    start = int(round(base.settle_s * fs))
    w5 = int(round(5.0 * fs))
    content = np.full((R, M, 2, 3), np.nan)  # [run, mode, (q_T, delta), bending mode]
    growth = np.full((R, M, 3), np.nan)
    growth5 = np.full((R, M, 3), np.nan)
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
    growing = np.any(growth > GROWTH_DB, axis=2)
    strict = res.stable & ~growing & ~limit_late
    return {"runs": list(runs), "stable": strict, "bounded": res.stable,
            "limit_late": limit_late, "clamps": res.servo_clamps,
            "content": content, "growth_db": growth, "growth_5s_db": growth5,
            "omega_factor": np.array([dr["omega"] for dr in draws])}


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


def _rms(y: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(y * y, axis=-1))


def _worker(args) -> dict:
    c, runs, path = args
    return run_chunk(c, runs, path)


def run_campaign(c: Campaign, *, workers: int = 1, vehicle_path: str | None = None,
                 progress: Callable[[int, int], None] | None = None) -> dict:
    """All chunks (in worker processes when ``workers`` > 1), assembled in run order."""
    chunks = [list(range(i, min(i + c.chunk, c.n_runs))) for i in range(0, c.n_runs, c.chunk)]
    parts: list[dict] = []
    done = 0
    if workers <= 1:
        for ch in chunks:
            parts.append(run_chunk(c, ch, vehicle_path))
            done += len(ch)
            if progress:
                progress(done, c.n_runs)
    else:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
        with ProcessPoolExecutor(max_workers=workers) as ex:
            for part in ex.map(_worker, [(c, ch, vehicle_path) for ch in chunks]):
                parts.append(part)
                done += len(part["runs"])
                if progress:
                    progress(done, c.n_runs)
    cat = {k: np.concatenate([p[k] for p in parts]) for k in
           ("stable", "bounded", "limit_late", "clamps", "content", "growth_db",
            "growth_5s_db", "omega_factor")}
    cat["runs"] = [r for p in parts for r in p["runs"]]
    return cat


def _dist(x: np.ndarray) -> dict:
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"n": 0}
    q = np.percentile(x, [0, 5, 50, 95, 100])
    return {"n": int(x.size), "min": float(q[0]), "p5": float(q[1]), "median": float(q[2]),
            "p95": float(q[3]), "max": float(q[4]), "mean": float(np.mean(x))}


def summarize_campaign(c: Campaign, res: dict) -> dict:
    """Stable fractions and suppression distributions per control mode (JSON-able)."""
    modes = list(c.modes)
    i0 = modes.index("none") if "none" in modes else None
    out = {"n_runs": c.n_runs, "seed": c.seed, "duration_s": c.duration_s,
           "flight_time_start_s": c.flight_time_start_s, "dispersion": vars(c.dispersion),
           "band_margin": c.band_margin, "modes": {}}
    content = res["content"]
    for m, name in enumerate(modes):
        st = res["stable"][:, m]
        rec = {"stable_fraction": float(np.mean(st)), "n_unstable": int(np.sum(~st)),
               "bounded_fraction": float(np.mean(res["bounded"][:, m])),
               "servo_limit_late_fraction": float(np.mean(res["limit_late"][:, m])),
               "unstable_runs": [int(res["runs"][i]) for i in np.flatnonzero(~st)][:50],
               "no_servo_limit_fraction": float(np.mean(res["clamps"][:, m] == 0)),
               "growing_fraction": [float(np.mean(res["growth_db"][:, m, j] > GROWTH_DB))
                                    for j in range(3)],
               "growing_fraction_5s": [float(np.mean(res["growth_5s_db"][:, m, j] > GROWTH_DB))
                                       for j in range(3)]}
        if i0 is not None and name != "none":
            with np.errstate(divide="ignore", invalid="ignore"):
                s = 20.0 * np.log10(content[:, m] / content[:, i0])
            rec["suppression_q_T_db"] = [_dist(s[:, 0, j]) for j in range(3)]
            rec["suppression_delta_db"] = [_dist(s[:, 1, j]) for j in range(3)]
        rec["bending_rms_q_T"] = [_dist(content[:, m, 0, j]) for j in range(3)]
        out["modes"][name] = rec
    return out


def fmt_table(summary: dict) -> str:
    """Markdown table of a campaign summary."""
    lines = ["| mode | stable | q_T supp. median [p95] dB (modes 1/2/3) | "
             "δ supp. median [p95] dB |", "|---|---|---|---|"]
    for name, rec in summary["modes"].items():
        def col(key: str, rec: dict = rec) -> str:
            if key not in rec:
                return "–"
            return " / ".join(f"{d['median']:.1f} [{d['p95']:.1f}]" if d.get("n") else "–"
                              for d in rec[key])
        lines.append(f"| {name} | {100 * rec['stable_fraction']:.1f} % | "
                     f"{col('suppression_q_T_db')} | {col('suppression_delta_db')} |")
    return "\n".join(lines)


def runs_per_second(n_runs: int, n_modes: int, wall: float) -> float:
    return n_runs / wall if wall > 0 else math.inf
