"""``flv-ros bound [--seeds N] [--workers W] [--json F] [--write F] [--bound-file F]``.

The L1 check of :mod:`flv_ros.core.analysis` closes the loop at flight time t_k over the
error of the frequency the proposed control acts at, eps_j = omega_used_j / omega_j - 1,
with |eps_j| <= L_j(t_k) (:mod:`flv_ros.core.freq_bound`).  This command measures that
error on the controller itself, ``mode=proposed``, seeds 0..N-1, both planes:

* one frozen-time scenario per flight-time point t_k of the vehicle (20 s),
* one time-varying run per flight segment [t_k, t_(k+1)] (moving frequencies),
* one run over the whole flight (the controller tracking from lift-off on), scored per
  segment,
* the default scenario.

Per run and mode the max |eps| from ``ACQUISITION_S`` after the mode's component came on
(:func:`flv_ros.core.metrics.used_frequency_error`, ``used_freq_error_rel`` of
``summary.json``).  Per point t_k the max over the runs (whole-flight run: its segments)
whose flight-time span contains t_k.  It prints that table, the stated bound next to it
and the worst runs; ``--write`` saves the measured table with its rounded-up bound (the format of
``data/freq_error_bound.yaml``).  Exit 1 when the stated bound (``--bound-file``, default
the packaged table) does not cover the measured max at some point.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from flv_ros.core.errors import InputError

# one case: (label, flight-time start s, duration s or None for the scenario's, frozen)
Case = tuple[str, float | None, float | None, bool]
FLIGHT = "flight"  # the whole flight in one run, scored per segment


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", type=int, default=10, help="seeds per scenario (default 10)")
    parser.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    parser.add_argument("--vehicle", help="vehicle YAML (default: the packaged vehicle)")
    parser.add_argument("--json", help="write the per-run errors to this JSON file")
    parser.add_argument("--write", help="write the measured bound table (YAML) to this file")
    parser.add_argument("--bound-file",
                        help="bound table to check (default: the packaged freq_error_bound.yaml)")


def cases_for(times: tuple[float, ...]) -> list[Case]:
    """Frozen points, the segments between consecutive points, the whole flight, the
    default scenario."""
    out: list[Case] = [(f"frozen {t:g}", float(t), None, True) for t in times]
    out += [(f"{a:g}-{b:g}", float(a), float(b - a), False)
            for a, b in zip(times[:-1], times[1:], strict=True)]
    if len(times) > 1:
        out.append((FLIGHT, float(times[0]), float(times[-1] - times[0]), False))
    out.append(("default", None, None, False))
    return out


def measure_case(job: tuple[str | None, Case, int]) -> dict:
    """One run (vehicle path or None, case, seed): ``windows``, each a flight-time span
    with the per-plane max |eps_used| inside it (one window = the whole run, except for
    the whole-flight case: one window per segment between the vehicle's points, the
    first-on time still that of the whole run)."""
    from flv_ros.core.analysis import ACQUISITION_S
    from flv_ros.core.closed_loop import simulate
    from flv_ros.core.metrics import used_frequency_error
    from flv_ros.core.scenario import load_scenario
    from flv_ros.core.vehicle import load_vehicle
    from flv_ros.tools.summary import summarize

    path, (label, start, duration, frozen), seed = job
    v = load_vehicle(path) if path else load_vehicle()
    sc = load_scenario(vehicle=v).with_overrides(seed=seed)
    if start is not None:
        sc = sc.with_overrides(flight_time_start_s=start, frozen_time=frozen)
    if duration is not None:
        sc = sc.with_overrides(duration_s=duration)
    result = simulate(v, sc, mode="proposed")
    if label != FLIGHT:
        s = summarize(result, sc)
        a = sc.flight_time_start_s
        windows = [{"span_s": [a, a if sc.frozen_time else a + sc.duration_s],
                    "pitch": s["used_freq_error_rel"], "yaw": s["yaw_used_freq_error_rel"]}]
    else:
        tf = sc.flight_times(result.t)
        times = [float(t) for t in v.times]
        windows = []
        for a, b in zip(times[:-1], times[1:], strict=True):
            w = (tf >= a) & (tf <= b)
            windows.append({"span_s": [a, b], **{
                p: used_frequency_error(result.omega_used[:, i, :],
                                        result.truth_omega[:, i, :], fs=sc.rate_hz,
                                        after_on_s=ACQUISITION_S, window=w)
                for i, p in enumerate(("pitch", "yaw"))}})
    return {"case": label, "seed": seed, "windows": windows}


def per_point_max(rows: list[dict], times: tuple[float, ...]) -> np.ndarray:
    """(n_points, 3) max |eps| over the run windows whose span contains each point; NaN
    where no run had the mode on."""
    out = np.full((len(times), 3), -np.inf)
    for r in rows:
        for w in r["windows"]:
            a, b = w["span_s"]
            e = np.array([[-np.inf if x is None else x for x in w[p]] for p in ("pitch", "yaw")])
            for k, t in enumerate(times):
                if a - 1e-9 <= t <= b + 1e-9:
                    out[k] = np.maximum(out[k], e.max(axis=0))
    return np.where(np.isinf(out), np.nan, out)


def run_errors(row: dict) -> dict[str, list[float | None]]:
    """Per plane the max over a run's windows (None: never on)."""
    out = {}
    for p in ("pitch", "yaw"):
        vals = np.array([[np.nan if x is None else x for x in w[p]] for w in row["windows"]])
        out[p] = [None if np.all(np.isnan(c)) else float(np.nanmax(c)) for c in vals.T]
    return out


def _write_atomic(path: Path, text: str) -> None:
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp",
                                   dir=path.parent if str(path.parent) else ".")
    except OSError as exc:
        raise InputError(f"cannot write ({exc.strerror})", source=str(path)) from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def run(args: argparse.Namespace) -> int:
    from flv_ros.core.analysis import ACQUISITION_S
    from flv_ros.core.freq_bound import FrequencyErrorBound, load_bound, round_up_bound
    from flv_ros.core.vehicle import load_vehicle

    if args.seeds < 1:
        raise InputError(f"must be >= 1, got {args.seeds}", source="--seeds")
    if args.workers < 1:
        raise InputError(f"must be >= 1, got {args.workers}", source="--workers")
    v = load_vehicle(args.vehicle) if args.vehicle else load_vehicle()
    stated = load_bound(args.bound_file)  # fail on a bad table before hours of runs
    for opt in ("json", "write"):
        target = getattr(args, opt)
        if target and not Path(target).resolve().parent.is_dir():
            raise InputError("directory does not exist", source=f"--{opt} {target}")
    times = tuple(float(t) for t in v.times)
    jobs = [(args.vehicle, c, s) for s in range(args.seeds) for c in cases_for(times)]
    rows: list[dict] = []
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for i, row in enumerate(pool.map(measure_case, jobs), 1):
            rows.append(row)
            sys.stderr.write(f"\r{i}/{len(jobs)} runs, {time.perf_counter() - t0:5.1f} s")
            sys.stderr.flush()
    sys.stderr.write("\n")
    measured = per_point_max(rows, times)
    print(f"controller frequency error, {len(rows)} runs x 2 planes, from {ACQUISITION_S:g} s "
          "after each component came on; max per flight-time point over the frozen run, "
          "the two adjacent segments and the default scenario where it passes (%):")
    print(f"{'t[s]':>6}  {'measured max 1/2/3':>20}  {'stated L 1/2/3':>18}")
    ok = True
    for k, t in enumerate(times):
        L = np.asarray(stated.at(t))
        covered = bool(np.all(np.isnan(measured[k]) | (measured[k] <= L)))
        ok &= covered
        print(f"{t:6.1f}  " + " ".join(f"{100 * x:6.2f}" for x in measured[k]) + "  "
              + " ".join(f"{100 * x:5.1f}" for x in L) + ("" if covered else "  NOT covered"))
    per_run = [(r, run_errors(r)) for r in rows]
    err = np.array([[np.nan if e is None else e for e in pe[p]] for _, pe in per_run
                    for p in ("pitch", "yaw")])
    for j in range(3):
        col = err[:, j][np.isfinite(err[:, j])]
        top = sorted(((e, r["case"], r["seed"], p) for r, pe in per_run
                      for p in ("pitch", "yaw") if (e := pe[p][j]) is not None),
                     reverse=True)[:3]
        print(f"  mode {j + 1}: pooled max {100 * np.max(col):5.2f}  "
              f"p95 {100 * np.percentile(col, 95):5.2f}  never on in "
              f"{int(np.isnan(err[:, j]).sum())} plane-runs; worst: "
              + ", ".join(f"{c} s{s} {p} {100 * e:.2f}" for e, c, s, p in top))
    if args.json:
        _write_atomic(Path(args.json), json.dumps(rows, indent=1) + "\n")
    if args.write:
        table = FrequencyErrorBound(times=times, bound=round_up_bound(measured),
                                    measured_max=measured, seeds=args.seeds, runs=len(rows))
        _write_atomic(Path(args.write), table.to_yaml(header=(
            "L of the L1 check per flight-time point: flv-ros bound --seeds "
            f"{args.seeds} (flv_ros.core.freq_bound).\nmeasured_max_rel: max |eps_used| "
            f"from {ACQUISITION_S:g} s after each component came on, over the runs through "
            "t_s;\nbound_rel: rounded up to the next half percent >= 0.4 points above.")))
    print("the stated L covers the measured max" if ok
          else "the stated L does NOT cover the measured max")
    return 0 if ok else 1
