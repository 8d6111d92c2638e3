"""Benchmark: the Monte Carlo campaign (``scripts/bench montecarlo [-- -n N --workers W]``).

Runs ``-n`` runs (default 1000) of 30 s, all four control modes per run, on ``--workers``
processes (default 2), and prints the wall time, runs/s, the N that fits in the 2-minute
target at the measured rate, the stable fraction per mode, and, as the baseline of the
same run, the scalar ``simulate()`` time of one run of one mode (so the speed-up of the
vectorized loop is a ratio measured on the same machine and load).
"""

from __future__ import annotations

import argparse
import time

from flv_ros.core.closed_loop import simulate
from flv_ros.core.montecarlo import Campaign, campaign_scenario, run_campaign, summarize_campaign
from flv_ros.core.vehicle import load_vehicle

TARGET_S = 120.0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench montecarlo")
    ap.add_argument("-n", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--chunk", type=int, default=250)
    ap.add_argument("--scalar-s", type=float, default=5.0,
                    help="seconds of scalar simulate() for the baseline")
    a = ap.parse_args(argv)
    c = Campaign(n_runs=a.n, duration_s=a.duration, chunk=a.chunk)
    v = load_vehicle()
    sc = campaign_scenario(c, v)
    t = time.perf_counter()
    simulate(v, sc, mode="proposed", duration=a.scalar_s)
    scalar = (time.perf_counter() - t) / a.scalar_s  # wall s per simulated s, one mode
    t = time.perf_counter()
    res = run_campaign(c, workers=a.workers)
    wall = time.perf_counter() - t
    s = summarize_campaign(c, res)
    rate = a.n / wall
    scalar_run = scalar * a.duration * len(c.modes)
    print(f"montecarlo: {a.n} runs x {len(c.modes)} modes x {a.duration:g} s, "
          f"{a.workers} workers: wall {wall:.1f} s, {rate:.2f} runs/s")
    met = "met" if a.n >= 1000 and wall <= TARGET_S else "not met"
    print(f"  N that fits in {TARGET_S:.0f} s: {int(rate * TARGET_S)}  "
          f"(target 1000 in {TARGET_S:.0f} s: {met})")
    print(f"  scalar simulate(): {scalar_run:.1f} s per run (all modes) -> speed-up "
          f"{scalar_run * rate:.1f}x")
    for m, r in s["modes"].items():
        print(f"  {m:15} stable {100 * r['stable_fraction']:.1f} %")
    return 0
