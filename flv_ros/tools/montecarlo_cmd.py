"""``flv-ros montecarlo -n N [--workers W] --out DIR``: dispersed-vehicle campaign.

Every run flies every control mode (paired, same dispersion and noise); see
:mod:`flv_ros.core.montecarlo` for the dispersions, the estimator bands and the metrics,
and :mod:`flv_ros.core.batch` for the vectorized loop.  Writes ``DIR/montecarlo.json``
(stable fractions, suppression distributions per mode, wall time) and
``DIR/montecarlo.md`` (the table); a progress bar goes to stderr.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

from flv_ros.core.batch import MODES
from flv_ros.core.errors import InputError
from flv_ros.core.montecarlo import Campaign, fmt_table, run_campaign, summarize_campaign


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-n", "--runs", type=int, default=1000, help="number of runs")
    parser.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    parser.add_argument("--out", required=True, help="output directory")
    parser.add_argument("--seed", type=int, default=1, help="campaign seed (default 1)")
    parser.add_argument("--duration", type=float, default=30.0, help="run length, s")
    parser.add_argument("--start", type=float, default=60.0, help="flight time at start, s")
    parser.add_argument("--modes", default=",".join(MODES),
                        help="comma-separated control modes (none is always included)")
    parser.add_argument("--chunk", type=int, default=250,
                        help="runs per batch (default 250: fewer, wider numpy steps)")
    parser.add_argument("--vehicle", help="vehicle YAML (default: the packaged vehicle)")


def _bar(done: int, total: int, t0: float) -> None:
    frac = done / max(total, 1)
    el = time.perf_counter() - t0
    eta = el / frac - el if frac > 0 else float("nan")
    n = int(30 * frac)
    sys.stderr.write(f"\r[{'#' * n}{'.' * (30 - n)}] {done}/{total} runs  "
                     f"{el:5.1f} s elapsed, eta {eta:5.1f} s")
    if done >= total:
        sys.stderr.write("\n")
    sys.stderr.flush()


def run(args: argparse.Namespace) -> int:
    if args.runs < 1:
        raise InputError(f"must be >= 1, got {args.runs}", source="-n")
    if args.workers < 1:
        raise InputError(f"must be >= 1, got {args.workers}", source="--workers")
    if args.chunk < 1:
        raise InputError(f"must be >= 1, got {args.chunk}", source="--chunk")
    if not (math.isfinite(args.duration) and args.duration > 5.0):
        raise InputError(f"must be > 5 s (the settle time), got {args.duration}",
                         source="--duration")
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    bad = [m for m in modes if m not in MODES]
    if bad:
        raise InputError(f"unknown mode {bad[0]!r}; available: {', '.join(MODES)}",
                         source="--modes")
    modes = tuple(m for m in MODES if m in modes or m == "none")
    c = Campaign(n_runs=args.runs, seed=args.seed, duration_s=args.duration,
                 flight_time_start_s=args.start, modes=modes)
    c = replace(c, chunk=min(args.chunk, max(1, math.ceil(args.runs / args.workers))))
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create output directory ({exc.__class__.__name__})",
                         source=str(out)) from None
    if args.vehicle:
        from flv_ros.core.scenario import check_window, load_scenario
        from flv_ros.core.vehicle import load_vehicle
        check_window(load_scenario().with_overrides(
            duration_s=args.duration, flight_time_start_s=args.start),
            load_vehicle(args.vehicle))
    t0 = time.perf_counter()
    res = run_campaign(c, workers=args.workers, vehicle_path=args.vehicle,
                       progress=lambda d, n: _bar(d, n, t0))
    wall = time.perf_counter() - t0
    summary = summarize_campaign(c, res)
    summary.update({"wall_s": wall, "workers": args.workers, "runs_per_s": args.runs / wall,
                    "chunk": c.chunk})
    (out / "montecarlo.json").write_text(json.dumps(summary, indent=1) + "\n")
    table = fmt_table(summary)
    (out / "montecarlo.md").write_text(
        f"# Monte Carlo: {args.runs} runs of {args.duration:g} s from t = {args.start:g} s, "
        f"seed {args.seed}\n\nwall {wall:.1f} s with {args.workers} worker(s), "
        f"{args.runs / wall:.2f} runs/s (every run flies {len(modes)} modes)\n\n{table}\n")
    print(table)
    print(f"wall {wall:.1f} s, {args.runs / wall:.2f} runs/s; wrote {out}/montecarlo.json")
    return 0
