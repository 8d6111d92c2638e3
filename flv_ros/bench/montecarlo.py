"""Benchmark: the Monte Carlo campaign on Dask against the process pool
(``scripts/bench montecarlo [-- -n N --workers W --task-size T --small M]``).

In one run, for each size (``--small`` runs first when given, then ``-n``, default
1000 runs of 30 s, all four designs per run): the campaign on the process pool of
:func:`flv_ros.core.montecarlo.run_campaign` (``--workers`` processes, chunks of
``min(250, ceil(n / workers))`` runs: the command's behaviour before Dask), then the
same campaign through ``flv-ros montecarlo``'s path (an embedded LocalCluster of
``--workers`` processes, tasks of ``--task-size`` runs (default: the pool's chunk, so
the batch loop is the same and the ratio is Dask's cost), every task written to a Parquet
store in a temporary directory; the cluster's start-up is counted).  Prints both wall
times, the ratio pool / Dask (>= 0.9: Dask costs at most 10 %), the per-run throughput,
the task size, and whether the stable flags of both are the same.  Optionally
(``--scalar-s``) the scalar ``simulate()`` time of one run as the vectorisation baseline.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from dataclasses import replace

import numpy as np

from flv_ros.campaign.runner import dask_client, run_tasks
from flv_ros.campaign.spec import CampaignSpec
from flv_ros.campaign.store import Store
from flv_ros.core.closed_loop import simulate
from flv_ros.core.montecarlo import Campaign, campaign_scenario, run_campaign
from flv_ros.core.vehicle import load_vehicle

RATIO_MIN = 0.9


def _dask(c: Campaign, workers: int) -> tuple[float, dict]:
    with tempfile.TemporaryDirectory() as d:
        spec = CampaignSpec(c)
        store = Store(d)
        t = time.perf_counter()
        with dask_client(workers) as client:
            store.create(spec.identity())
            run_tasks(client, spec, store)
        res = store.read()
        return time.perf_counter() - t, res


def compare(n: int, duration: float, workers: int, task_size: int = 0) -> float:
    """Pool then Dask on one campaign of ``n`` runs; prints the lines, returns the ratio."""
    pool_c = Campaign(n_runs=n, duration_s=duration,
                      chunk=min(250, max(1, math.ceil(n / workers))))
    t = time.perf_counter()
    ref = run_campaign(pool_c, workers=workers)
    pool = time.perf_counter() - t
    task_size = task_size or pool_c.chunk
    dask_c = replace(pool_c, chunk=task_size)
    wall, res = _dask(dask_c, workers)
    ratio = pool / wall
    same = bool(np.array_equal(ref["stable"], res["stable"]))
    ok = "met" if ratio >= RATIO_MIN else "NOT met"
    print(f"montecarlo {n} runs x {len(pool_c.modes)} designs x {duration:g} s, "
          f"{workers} workers:")
    print(f"  process pool (chunks of {pool_c.chunk}): wall {pool:.1f} s, "
          f"{n / pool:.2f} runs/s")
    print(f"  Dask LocalCluster (tasks of {task_size} runs, {len(dask_c.tasks())} tasks, "
          f"Parquet store): wall {wall:.1f} s, {n / wall:.2f} runs/s "
          f"({wall / n * workers:.2f} worker-s per run)")
    print(f"  ratio pool/Dask {ratio:.3f} (>= {RATIO_MIN}: {ok}); stable flags identical: "
          f"{same}")
    return ratio


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench montecarlo")
    ap.add_argument("-n", type=int, default=1000)
    ap.add_argument("--small", type=int, default=0, help="also a campaign of this size, first")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--task-size", type=int, default=0,
                    help="runs per Dask task (default: the pool's chunk, the same batch)")
    ap.add_argument("--scalar-s", type=float, default=0.0,
                    help="seconds of scalar simulate() for the vectorisation baseline")
    a = ap.parse_args(argv)
    if a.scalar_s > 0:
        v = load_vehicle()
        sc = campaign_scenario(Campaign(duration_s=a.duration), v)
        t = time.perf_counter()
        simulate(v, sc, mode="proposed", duration=a.scalar_s)
        per_run = (time.perf_counter() - t) / a.scalar_s * a.duration * 4
        print(f"scalar simulate(): {per_run:.1f} s per run (4 designs)")
    for n in ([a.small] if a.small else []) + [a.n]:
        compare(n, a.duration, a.workers, a.task_size)
    return 0
