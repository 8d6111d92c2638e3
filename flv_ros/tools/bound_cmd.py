"""``flv-ros bound [--seeds N] [--workers W] [--json FILE]``: measure the bound L.

The L1 check of :mod:`flv_ros.core.analysis` closes the loop over the error of the
frequency the proposed control acts at, eps_j = omega_used_j / omega_j - 1, with
|eps_j| <= L_j (``FREQ_ERROR_BOUND_CL``).  This command measures that error on the
controller itself: the default scenario and one frozen-time scenario per flight-time
point of the vehicle, each with seeds 0..N-1, both planes, ``mode=proposed``; per run and
mode the max |eps| from ``ACQUISITION_S`` after the mode's component came on
(:func:`flv_ros.core.metrics.used_frequency_error`, the ``used_freq_error_rel`` field of
``summary.json``).  It prints the per-mode max and 95th percentile over the runs, the
worst runs, and whether the stated L covers the max; exit 1 when it does not.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from flv_ros.core.errors import InputError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", type=int, default=10, help="seeds per scenario (default 10)")
    parser.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    parser.add_argument("--vehicle", help="vehicle YAML (default: the packaged vehicle)")
    parser.add_argument("--json", help="write the per-run errors to this JSON file")


def _one(job: tuple[str | None, float | None, int]) -> dict:
    from flv_ros.core.closed_loop import simulate
    from flv_ros.core.scenario import load_scenario
    from flv_ros.core.vehicle import load_vehicle
    from flv_ros.tools.summary import summarize

    path, t, seed = job
    v = load_vehicle(path) if path else load_vehicle()
    sc = load_scenario(vehicle=v).with_overrides(seed=seed)
    if t is not None:
        sc = sc.with_overrides(flight_time_start_s=t, frozen_time=True)
    s = summarize(simulate(v, sc, mode="proposed"), sc)
    return {"case": "default" if t is None else t, "seed": seed,
            "pitch": s["used_freq_error_rel"], "yaw": s["yaw_used_freq_error_rel"]}


def run(args: argparse.Namespace) -> int:
    from flv_ros.core.analysis import ACQUISITION_S, FREQ_ERROR_BOUND_CL
    from flv_ros.core.vehicle import load_vehicle

    if args.seeds < 1:
        raise InputError(f"must be >= 1, got {args.seeds}", source="--seeds")
    if args.workers < 1:
        raise InputError(f"must be >= 1, got {args.workers}", source="--workers")
    v = load_vehicle(args.vehicle) if args.vehicle else load_vehicle()
    cases: list[float | None] = [None, *(float(t) for t in v.times)]
    jobs = [(args.vehicle, t, s) for s in range(args.seeds) for t in cases]
    rows: list[dict] = []
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for i, row in enumerate(pool.map(_one, jobs), 1):
            rows.append(row)
            sys.stderr.write(f"\r{i}/{len(jobs)} runs, {time.perf_counter() - t0:5.1f} s")
            sys.stderr.flush()
    sys.stderr.write("\n")
    err = np.array([[np.nan if e is None else e for e in r[p]] for r in rows
                    for p in ("pitch", "yaw")])  # (2 runs, 3)
    bound = np.asarray(FREQ_ERROR_BOUND_CL)
    worst = np.nanmax(err, axis=0)
    print(f"controller frequency error, {len(rows)} runs x 2 planes, from {ACQUISITION_S:g} s "
          "after each component came on (%):")
    for j in range(3):
        col = err[:, j][np.isfinite(err[:, j])]
        top = sorted(((e, r["case"], r["seed"], p) for r in rows for p in ("pitch", "yaw")
                      if (e := r[p][j]) is not None), reverse=True)[:3]
        print(f"  mode {j + 1}: max {100 * worst[j]:5.2f}  p95 {100 * np.percentile(col, 95):5.2f}"
              f"  L {100 * bound[j]:4.1f}  worst: "
              + ", ".join(f"{c} s{s} {p} {100 * e:.2f}" for e, c, s, p in top))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    ok = bool(np.all(worst <= bound))
    print("L covers the measured max" if ok else "L does NOT cover the measured max")
    return 0 if ok else 1
