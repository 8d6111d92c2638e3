"""Estimators on realistic signals: the buffet-driven narrowband family and the recorded
``proposed`` closed loop (part of ``scripts/bench estimator``; issue 14 item 4).

Narrowband family (:func:`flv_ros.core.signals.buffet_signal`): three lightly damped
modes (zeta drawn in 0.005-0.02 per seed) driven by white noise, frequencies along the
packaged vehicle's pitch table over 90-110 s of flight at the real rate (mode 1 20.5 ->
23.5 rad/s, 0.7 %/s; the table is linear between its points), the default
fades (mode 2 absent over 8-12 s, mode 3 fading in at 3-4 s), SNR 0 / 10 / 20 dB, seeds
0..``seeds``-1.  Scores per estimator and mode, pooled over the seeds:

- ``p95`` -- 95th percentile of |omega_hat - omega| / omega after 3 s while the mode is at
  least half its full level (the truth: the plant's omega_j, which is the pole);
- ``false lock`` -- the fraction of the samples with the mode absent (level 0, from
  0.5 s after it left) where the estimator says locked.

Target (issue 14) at 10 dB: p95 <= 2 % per mode and no false lock; ``met`` as measured.

Closed-loop recording: the offline ``proposed`` closed loop of the default scenario
(:func:`flv_ros.core.closed_loop.simulate`, pitch INS rate), scored by the steady RMS
error over the second half against the plant's omega_j and against the frozen
closed-loop bending poles of the ``proposed`` loop at the same flight times
(:func:`flv_ros.bench.estimator_cases.closed_loop_poles`): first the loop's own
estimator output (``omega_hat``, the tracked frequency the control acts at, and the
sub-band ``omega_subband`` under it), then every estimator run on the recorded rate.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from flv_ros.core.estimator import Band
from flv_ros.core.signals import TestSignal, buffet_signal

TARGET_P95 = 0.02
FAMILY_WINDOW = (90.0, 110.0)  # flight-time window of the profile, s (flown at real rate)


def family_signal(snr_db: float, seed: int, duration: float = 20.0) -> TestSignal:
    """One signal of the family (module docstring); ``duration`` = the window's length
    flies the profile at the real flight rate."""
    from flv_ros.core.vehicle import load_vehicle

    v = load_vehicle()
    sel = (v.times >= FAMILY_WINDOW[0]) & (v.times <= FAMILY_WINDOW[1])
    return buffet_signal(duration=duration, profile_times=v.times[sel],
                         profile_omega=v.modal_omega("pitch")[sel], snr_db=snr_db, seed=seed)


def family_scores(sig: TestSignal, omega: np.ndarray, lock: np.ndarray
                  ) -> tuple[list[np.ndarray], np.ndarray]:
    """(per mode the relative errors scored for p95, per mode the false-lock flags)."""
    err = np.abs(omega - sig.omega) / sig.omega
    errs, false = [], []
    for j in range(sig.omega.shape[1]):
        full = sig.amplitude[:, j].max()
        present = (sig.amplitude[:, j] >= 0.5 * full) & (sig.t >= 3.0)
        absent = sig.amplitude[:, j] == 0.0
        # from 0.5 s after the mode left (the detectors need a moment to see it go)
        left = np.convolve(~absent, np.ones(int(0.5 * sig.fs)), mode="full")[:absent.size] == 0
        errs.append(err[present, j])
        false.append(lock[absent & left, j])
    return errs, false


def run_family(estimators: dict[str, Callable[[Sequence[Band], float], object]],
               bands: Sequence[Band], run, seeds: int = 2,
               snrs: Sequence[float] = (0.0, 10.0, 20.0)) -> list[dict]:
    """Rows {estimator, snr, p95 (3,), false_lock (3,), met} pooled over seeds."""
    rows = []
    for snr in snrs:
        sigs = [family_signal(snr, seed) for seed in range(seeds)]
        for name, make in estimators.items():
            errs: list[list[np.ndarray]] = [[], [], []]
            fl: list[list[np.ndarray]] = [[], [], []]
            for sig in sigs:
                omega, lock, _ = run(make(bands, sig.fs), sig.q)
                e, f = family_scores(sig, omega, lock)
                for j in range(3):
                    errs[j].append(e[j])
                    fl[j].append(f[j])
            p95 = np.array([np.percentile(np.concatenate(e), 95) for e in errs])
            false = np.array([np.mean(np.concatenate(f)) if sum(x.size for x in f) else
                              np.nan for f in fl])
            met = bool(np.all(p95 <= TARGET_P95) and np.all(np.nan_to_num(false) == 0.0))
            rows.append({"estimator": name, "snr": snr, "p95": p95, "false_lock": false,
                         "met": met})
    return rows


def print_family(rows: list[dict], seeds: int) -> None:
    print(f"\nNarrowband family (buffet-driven, zeta 0.005-0.02, vehicle pitch table "
          f"{FAMILY_WINDOW[0]:g}-{FAMILY_WINDOW[1]:g} s at the flight rate, fades), "
          f"seeds 0..{seeds - 1}: "
          "p95 error after 3 s while present, %; false lock while absent, % of samples")
    print(f"| {'estimator':<16} | {'SNR':>4} | {'p95_1':>6} | {'p95_2':>6} | {'p95_3':>6} | "
          f"{'false_2':>7} | {'false_3':>7} | target met |")
    for r in rows:
        f = [("-" if math.isnan(x) else f"{100 * x:.1f}") for x in r["false_lock"]]
        met = ("yes" if r["met"] else "no") if r["snr"] == 10.0 else ""
        print(f"| {r['estimator']:<16} | {r['snr']:>4g} | {100 * r['p95'][0]:6.2f} | "
              f"{100 * r['p95'][1]:6.2f} | {100 * r['p95'][2]:6.2f} | {f[1]:>7} | {f[2]:>7} | "
              f"{met:>10} |")
    print("target (issue 14) at 10 dB: p95 <= 2 % per mode, no false lock")


def proposed_closed_loop(estimators, run, poles_fn, duration: float | None = None) -> None:
    """Score every estimator on the recorded ``proposed`` closed loop (module docstring)."""
    from flv_ros.core.closed_loop import simulate
    from flv_ros.core.estimator import bands_from_table
    from flv_ros.core.scenario import load_scenario
    from flv_ros.core.vehicle import load_vehicle

    v = load_vehicle()
    sc = load_scenario(vehicle=v)
    res = simulate(v, sc, mode="proposed", duration=duration)
    q = np.asarray(res.ins_rate[:, 0], dtype=float)
    truth = np.asarray(res.truth_omega[:, 0, :], dtype=float)
    ft = np.asarray(res.flight_time, dtype=float)
    t = np.asarray(res.t)
    steady = t >= t[-1] / 2
    grid = np.arange(math.floor(ft[0]), math.ceil(ft[-1]) + 1e-9, 1.0)
    poles = poles_fn(grid, mode="proposed")
    cl = np.column_stack([np.interp(ft, grid, poles[:, j]) for j in range(3)])
    bands = bands_from_table(v.times, v.modal_omega("pitch"))
    print(f"\nRecorded proposed closed loop (default scenario, {t[-1]:.0f} s, pitch): steady "
          "RMS error over the second half, % -- vs the plant's omega_j | vs the frozen "
          "closed-loop poles")
    def score(name: str, omega: np.ndarray) -> None:
        e_p = np.sqrt(np.mean((np.abs(omega - truth) / truth)[steady] ** 2, axis=0))
        e_c = np.sqrt(np.mean((np.abs(omega - cl) / cl)[steady] ** 2, axis=0))
        print(f"  {name:<16} " + " / ".join(f"{100 * x:.2f}" for x in e_p) + "  |  "
              + " / ".join(f"{100 * x:.2f}" for x in e_c))

    # the loop's own estimator output: omega_hat (tracked) and the sub-band's under it
    score("estimator (loop)", np.asarray(res.omega_hat[:, 0, :], dtype=float))
    score("  its sub-band", np.asarray(res.omega_subband[:, 0, :], dtype=float))
    for name, make in estimators.items():
        omega, _, _ = run(make(bands, float(res.rate_hz)), np.nan_to_num(q))
        score(name, omega)
