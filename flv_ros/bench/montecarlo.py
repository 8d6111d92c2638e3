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
times and CPU seconds (this process and its worker processes), the ratios pool / Dask
(wall >= 0.9: Dask costs at most 10 %), the per-run throughput, the task size, and
whether the stable flags of both are the same.  ``--abba`` runs pool, Dask, Dask, pool
and compares the means (a load that drifts linearly cancels).  Optionally
(``--scalar-s``) the scalar ``simulate()`` time of one run as the vectorisation baseline.
"""

from __future__ import annotations

import argparse
import math
import resource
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


def _cpu() -> float:
    """CPU seconds of this process and its reaped children (the pool's and the
    LocalCluster's worker processes are children, reaped when they close)."""
    me, ch = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + ch.ru_utime + ch.ru_stime


def _pool(c: Campaign, workers: int) -> tuple[float, float, dict]:
    t, cpu = time.perf_counter(), _cpu()
    res = run_campaign(c, workers=workers)
    return time.perf_counter() - t, _cpu() - cpu, res


def _dask(c: Campaign, workers: int) -> tuple[float, float, dict]:
    with tempfile.TemporaryDirectory() as d:
        spec = CampaignSpec(c)
        store = Store(d)
        t, cpu = time.perf_counter(), _cpu()
        with dask_client(workers) as client:
            store.create(spec.identity())
            run_tasks(client, spec, store)
        res = store.read()
        return time.perf_counter() - t, _cpu() - cpu, res


def compare(n: int, duration: float, workers: int, task_size: int = 0,
            abba: bool = False) -> float:
    """Pool then Dask (``abba``: pool, Dask, Dask, pool, each side's mean) on one campaign
    of ``n`` runs; prints the lines, returns the wall ratio pool / Dask."""
    pool_c = Campaign(n_runs=n, duration_s=duration,
                      chunk=min(250, max(1, math.ceil(n / workers))))
    task_size = task_size or pool_c.chunk
    dask_c = replace(pool_c, chunk=task_size)
    order = ("pool", "dask", "dask", "pool") if abba else ("pool", "dask")
    got: dict[str, list] = {"pool": [], "dask": []}
    for side in order:
        got[side].append(_pool(pool_c, workers) if side == "pool" else
                          _dask(dask_c, workers))
    pool, pool_cpu = (float(np.mean([g[i] for g in got["pool"]])) for i in (0, 1))
    wall, cpu = (float(np.mean([g[i] for g in got["dask"]])) for i in (0, 1))
    ratio = pool / wall
    same = all(np.array_equal(got["pool"][0][2]["stable"], g[2]["stable"])
               for g in got["pool"] + got["dask"])
    ok = "met" if ratio >= RATIO_MIN else "NOT met"
    each = (lambda side: " (" + ", ".join(f"{g[0]:.1f}" for g in got[side]) + ")") if abba \
        else (lambda side: "")
    print(f"montecarlo {n} runs x {len(pool_c.modes)} designs x {duration:g} s, "
          f"{workers} workers{', order pool-Dask-Dask-pool' if abba else ''}:")
    print(f"  process pool (chunks of {pool_c.chunk}): wall {pool:.1f} s{each('pool')}, "
          f"{n / pool:.2f} runs/s, CPU {pool_cpu:.1f} s ({pool_cpu / n:.2f} s per run)")
    print(f"  Dask LocalCluster (tasks of {task_size} runs, {len(dask_c.tasks())} tasks, "
          f"Parquet store): wall {wall:.1f} s{each('dask')}, {n / wall:.2f} runs/s, "
          f"CPU {cpu:.1f} s ({cpu / n:.2f} s per run)")
    print(f"  ratio pool/Dask: wall {ratio:.3f} (>= {RATIO_MIN}: {ok}), CPU "
          f"{pool_cpu / cpu:.3f}; stable flags identical: {same}")
    return ratio


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench montecarlo")
    ap.add_argument("-n", type=int, default=1000)
    ap.add_argument("--small", type=int, default=0, help="also a campaign of this size, first")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--task-size", type=int, default=0,
                    help="runs per Dask task (default: the pool's chunk, the same batch)")
    ap.add_argument("--abba", action="store_true",
                    help="pool, Dask, Dask, pool (a loaded machine: cancels a linear drift)")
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
        compare(n, a.duration, a.workers, a.task_size, a.abba)
    return 0
