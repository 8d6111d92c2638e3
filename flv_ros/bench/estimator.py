"""Benchmark: the sub-band estimator against the reference estimators (``scripts/bench estimator``):
full-band RLS (high-order AR), windowed IpDFT, ANF cascade, ESPRIT, FFT peak tracker.

Same signals, same bands, same high-pass for all.  After the tone table, the narrowband
(buffet) family and the recorded ``proposed`` closed loop
(:mod:`flv_ros.bench.estimator_family`).  The true modal frequencies
(18, 46, 94 rad/s) differ from the bands' nominal values (geometric centres of 12:30,
35:60, 75:120 rad/s), so an estimator that never locks is not rewarded.

Metrics (DESIGN §7):

- ``err_j`` -- steady relative error of mode j: RMS of ``|omega_hat - omega|/omega`` over
  the steady window (the last half of the run, or the last 3 s before a step), %.
- ``settle`` -- for onset/step cases, the time from the event until every mode's error
  stays <= 2 % (``inf``: never within the run), s.
- ``track`` -- drift case: RMS relative error over the ramp (from 1 s after its start to
  its end), worst mode, %.
- ``us/sample`` -- wall time of ``update`` per sample in this process.

Input-output rows (``sub-band+δ ref``: :class:`SubbandEstimator` with
``reference="arx"``, fed the rate and the command, module docstring step 7) on the signals
that have a command: the closed-loop recording (truth: the plant's modal frequencies,
not the closed-loop poles the output-only estimators see), the same loop with a 2 mrad
RMS white dither added to the command (the only in-band excitation of the command not
computed from the measured rate), and an open-loop input-output record (three unit-RMS
modes driven by a known white input through a 20 ms delay, 20 dB per mode).  Below
the table, the frozen closed-loop pole frequencies at the recording's flight times
(:mod:`flv_ros.core.linear_loop`) and the output-only estimators' error against them.

Below the table, the onset case over ``--seeds`` noise seeds (default 24): per mode, the
minimum / median / maximum settle time (the T target is every mode within 1.0 s), for the
sub-band estimator and the IpDFT.

``--hour`` (on by default) also runs the sub-band estimator for one hour of synthetic
signal at 500 Hz and compares its last minute with a fresh estimator started on that
few minutes (same twiddle and decimation phase): any drift of the filter bank would show as a
difference.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable, Sequence

import numpy as np

from flv_ros.bench.estimator_cases import (
    cases,
    closed_loop_case,
    closed_loop_dither_case,
    closed_loop_poles,
    io_case,
)
from flv_ros.core.estimator import Band, SubbandEstimator
from flv_ros.core.reference_estimators import (
    ANFCascadeEstimator,
    ESPRITEstimator,
    FFTPeakTracker,
    FullbandRLSEstimator,
    IpDFTEstimator,
)
from flv_ros.core.signals import DEFAULT_BANDS, TestSignal, modal_signal

SETTLE_TOL = 0.02


def default_bands() -> tuple[Band, ...]:
    """Bench bands: 12:30, 35:60, 75:120 rad/s, nominal at the geometric centre."""
    return tuple(Band(lo, hi, math.sqrt(lo * hi)) for lo, hi in DEFAULT_BANDS)


ESTIMATORS: dict[str, Callable[[Sequence[Band], float], object]] = {
    "sub-band": lambda b, fs: SubbandEstimator(b, fs),
    "full-band RLS": lambda b, fs: FullbandRLSEstimator(b, fs),
    "IpDFT (Hann)": lambda b, fs: IpDFTEstimator(b, fs),
    "ANF cascade": lambda b, fs: ANFCascadeEstimator(b, fs),
    "ESPRIT": lambda b, fs: ESPRITEstimator(b, fs),
    "FFT tracker": lambda b, fs: FFTPeakTracker(b, fs),
}


def run_estimator(est, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Feed ``q`` sample by sample; return omega_hat (n, m), lock (n, m), µs/sample."""
    n = q.size
    m = len(est.bands)
    omega = np.empty((n, m))
    lock = np.empty((n, m), dtype=bool)
    upd = est.update
    outs = []
    t0 = time.perf_counter()
    for v in q.tolist():
        outs.append(upd(v))
    dt = time.perf_counter() - t0
    last, row = None, None
    for i, o in enumerate(outs):
        if o is not last:
            last, row = o, (o.omega_hat, o.lock)
        omega[i], lock[i] = row
    return omega, lock, dt / max(n, 1) * 1e6


def rel_error(omega_hat: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """``|omega_hat - omega| / omega`` elementwise."""
    return np.abs(omega_hat - truth) / truth


def steady_error(err: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """RMS of the relative error per mode over ``mask``."""
    return np.sqrt(np.mean(err[mask] ** 2, axis=0))


def settle_time(t: np.ndarray, err: np.ndarray, t_event: float, *, tol: float = SETTLE_TOL,
                t_end: float | None = None, modes: Sequence[int] | None = None) -> float:
    """Time after ``t_event`` until the error of every mode stays <= ``tol`` (until ``t_end``)."""
    sel = (t >= t_event) & (t <= (t[-1] if t_end is None else t_end))
    tt, ee = t[sel], err[sel]
    if modes is not None:
        ee = ee[:, list(modes)]
    bad = np.nonzero(np.any(ee > tol, axis=1))[0]
    if bad.size == 0:
        return 0.0
    if bad[-1] == tt.size - 1:
        return math.inf
    return float(tt[bad[-1] + 1] - t_event)


def run_reference(bands, q: np.ndarray, delta: np.ndarray, fs: float,
                  **kwargs) -> tuple[np.ndarray, np.ndarray, float]:
    """The input-output estimator (step 7) over ``(q, delta)``; like :func:`run_estimator`."""
    est = SubbandEstimator(bands, fs, reference="arx", **kwargs)
    t0 = time.perf_counter()
    out = est.process(q, delta)
    dt = time.perf_counter() - t0
    return out["omega_hat"], out["lock"], dt / max(q.size, 1) * 1e6


def score(sig: TestSignal, spec: dict, omega: np.ndarray, lock: np.ndarray, bands) -> dict:
    """Metrics of one run (see the module docstring)."""
    err = rel_error(omega, sig.omega)
    res: dict = {"err": steady_error(err, spec["steady"])}
    if "event" in spec:
        t_end = spec.get("event_end")
        res["settle"] = settle_time(sig.t, err, spec["event"], t_end=t_end)
    if "track" in spec:
        res["track"] = float(np.max(steady_error(err, spec["track"])))
    if "absent" in spec:
        j = spec["absent"]
        res["err"][j] = np.nan
        res["absent_lock"] = float(np.mean(lock[spec["steady"], j]))
        res["absent_dev"] = float(np.max(np.abs(omega[:, j] - bands[j].nominal)))
    return res


def hour_run(fs: float = 500.0, hours: float = 1.0) -> dict:
    """One-hour stationary run: last-minute output vs a fresh estimator on that minute."""
    bands = default_bands()
    sig = modal_signal(fs=fs, duration=3600.0 * hours, snr_db=20, seed=42)
    est = SubbandEstimator(bands, fs)
    n = sig.q.size
    t0 = time.perf_counter()
    full = est.process(sig.q)
    wall = time.perf_counter() - t0
    # fresh estimator started on a sample-clock period boundary inside the last minute
    period = est.n_dft * est.decimation  # twiddle index and decimation phase both repeat
    start = ((n - int(240 * fs)) // period + 1) * period
    fresh = SubbandEstimator(bands, fs).process(sig.q[start:])
    tail = slice(start + int(20 * fs), n)  # after the fresh one's windows have filled
    diff = np.max(np.abs(full["omega_hat"][tail] - fresh["omega_hat"][int(20 * fs):]))
    err_first = steady_error(rel_error(full["omega_hat"], sig.omega), (sig.t >= 5) & (sig.t < 65))
    err_last = steady_error(rel_error(full["omega_hat"], sig.omega), sig.t >= sig.t[-1] - 60)
    return {"samples": n, "wall_s": wall, "max_diff": float(diff),
            "err_first_min": err_first, "err_last_min": err_last}


def onset_seeds(n_seeds: int = 24, fs: float = 500.0, snr_db: float = 20.0,
                names: Sequence[str] = ("sub-band", "IpDFT (Hann)")) -> dict[str, np.ndarray]:
    """Per-mode settle time after a simultaneous onset at 1 s over seeds 0..n_seeds-1.

    Returns ``{estimator name: array (n_seeds, n_modes)}`` of :func:`settle_time` per mode
    (the T target: every mode within 1.0 s at 20 dB).
    """
    bands = default_bands()
    out: dict[str, list[list[float]]] = {name: [] for name in names}
    for seed in range(n_seeds):
        sig = modal_signal(fs=fs, duration=5.0, snr_db=snr_db, seed=seed, onset=1.0)
        for name in names:
            omega, _, _ = run_estimator(ESTIMATORS[name](bands, fs), sig.q)
            err = rel_error(omega, sig.omega)
            out[name].append([settle_time(sig.t, err, 1.0, modes=[j])
                              for j in range(len(bands))])
    return {name: np.array(v) for name, v in out.items()}


def _fmt(v: float, spec: str = ".2f") -> str:
    if v is None:
        return "-"
    if isinstance(v, float) and math.isnan(v):
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "never"
    return format(v, spec)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark and print the table; returns 0."""
    parser = argparse.ArgumentParser(prog="bench estimator", description=__doc__.split("\n")[0])
    parser.add_argument("--no-hour", action="store_true", help="skip the one-hour drift run")
    parser.add_argument("--no-sim", action="store_true", help="skip the closed-loop case")
    parser.add_argument("--family-seeds", type=int, default=2,
                        help="seeds of the narrowband family (0: skip it)")
    parser.add_argument("--seeds", type=int, default=24,
                        help="noise seeds of the per-mode onset settle summary (0: skip)")
    args = parser.parse_args(argv)
    fs = 500.0
    bands = default_bands()
    all_cases = cases(fs)
    all_cases.append(io_case(fs))
    if not args.no_sim:
        try:
            cl = closed_loop_case()
            cld = closed_loop_dither_case()
        except Exception as exc:  # the bench reports, never hides, a failing simulator
            print(f"closed-loop case skipped: {type(exc).__name__}: {exc}")
            cl = cld = None
        if cl is not None:
            all_cases += [cl, cld]
    print("Bending-frequency estimators, fs = 500 Hz, bands 12:30, 35:60, 75:120 rad/s")
    print("err_j: steady RMS relative error (%); settle: s to stay within 2 %; "
          "track: RMS error over the drift (%)")
    head = (f"| {'signal':<32} | {'estimator':<14} | {'err_1 %':>7} | {'err_2 %':>7} | "
            f"{'err_3 %':>7} | {'settle s':>8} | {'track %':>7} | {'us/sample':>9} |")
    print(head)
    print("|" + "|".join("-" * (len(c)) for c in head.split("|")[1:-1]) + "|")
    cl_rows: dict[str, np.ndarray] = {}
    for name, sig, spec in all_cases:
        sig_bands = bands
        if name.startswith("closed loop"):
            from flv_ros.core.estimator import bands_from_table
            from flv_ros.core.vehicle import load_vehicle

            v = load_vehicle()
            sig_bands = bands_from_table(v.times, v.modal_omega("pitch"))
        runs = list(ESTIMATORS.items())
        if "delta" in spec:
            runs.append(("sub-band+δ ref", None))
        for ename, make in runs:
            if make is None:
                omega, lock, us = run_reference(sig_bands, sig.q, spec["delta"], sig.fs)
            else:
                omega, lock, us = run_estimator(make(sig_bands, sig.fs), sig.q)
            if "flight_time" in spec:
                cl_rows[ename] = omega
            r = score(sig, spec, omega, lock, sig_bands)
            e = [_fmt(100 * float(x), ".3f") for x in r["err"]]
            track = _fmt(100 * r["track"], ".3f") if "track" in r else "-"
            extra = ""
            if "absent_lock" in r:
                extra = (f"  (absent: lock {100 * r['absent_lock']:.0f} % of steady, "
                         f"max |w - nominal| {r['absent_dev']:.2f} rad/s)")
            print(f"| {name:<32} | {ename:<14} | {e[0]:>7} | {e[1]:>7} | {e[2]:>7} | "
                  f"{_fmt(r.get('settle'), '.2f'):>8} | {track:>7} | "
                  f"{us:>9.1f} |{extra}")
    if cl_rows and cl is not None:
        _, sig, spec = cl
        ft = spec["flight_time"]
        grid = np.arange(math.floor(ft[0]), math.ceil(ft[-1]) + 1e-9, 1.0)
        poles = closed_loop_poles(grid)
        cl_t = np.array([np.interp(ft, grid, poles[:, j]) for j in range(poles.shape[1])]).T
        print("\nClosed-loop recording: frozen closed-loop bending poles |s| (mode none) vs the "
              "plant's omega_j")
        for i in range(0, grid.size, 3):
            w = sig.omega[np.argmin(np.abs(ft - grid[i]))]
            cells = "  ".join(f"{poles[i, j]:.3f} ({100 * (poles[i, j] / w[j] - 1):+.2f} %)"
                              for j in range(poles.shape[1]))
            print(f"  flight time {grid[i]:.0f} s: {cells}")
        print("  steady RMS error against the closed-loop poles, % (against omega_j in the table):")
        for ename, omega in cl_rows.items():
            e = steady_error(rel_error(omega, cl_t), spec["steady"])
            print(f"    {ename:<16} " + " / ".join(f"{100 * x:.3f}" for x in e))
    if args.seeds > 0:
        res = onset_seeds(args.seeds, fs)
        print(f"\nOnset at 1 s, 20 dB, seeds 0..{args.seeds - 1}: settle per mode, s "
              "(min / median / max)")
        for name, a in res.items():
            cells = "  ".join(
                f"mode {j + 1} {_fmt(float(a[:, j].min()))} / "
                f"{_fmt(float(np.median(a[:, j])))} / {_fmt(float(a[:, j].max()))}"
                for j in range(a.shape[1]))
            worst = float(np.max(a))
            print(f"  {name:<14} {cells}   (all modes <= 1.0 s: "
                  f"{int(np.sum(np.all(a <= 1.0, axis=1)))}/{a.shape[0]} seeds; "
                  f"worst {_fmt(worst)} s)")
    if args.family_seeds > 0:
        from flv_ros.bench.estimator_family import print_family, run_family

        print_family(run_family(ESTIMATORS, bands, run_estimator, args.family_seeds),
                     args.family_seeds)
    if not args.no_sim:
        from flv_ros.bench.estimator_family import proposed_closed_loop

        proposed_closed_loop(ESTIMATORS, run_estimator, closed_loop_poles)
    if not args.no_hour:
        h = hour_run(fs)
        print(f"\nOne-hour run (sub-band, 20 dB, {h['samples']} samples, "
              f"{h['wall_s']:.1f} s wall): "
              f"max |omega_hat(long run) - omega_hat(fresh start)| over the last minutes = "
              f"{h['max_diff']:.3e} rad/s; steady error first minute "
              f"{np.round(100 * h['err_first_min'], 3)} %, last minute "
              f"{np.round(100 * h['err_last_min'], 3)} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
