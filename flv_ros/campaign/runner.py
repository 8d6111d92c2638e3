"""Running a campaign's tasks on Dask distributed, into the store, as they finish.

* The cluster: an embedded ``LocalCluster`` of ``workers`` processes, one thread each,
  BLAS single-threaded (the batch loop is vectorised over runs: one core per task), or
  an existing scheduler (``--scheduler tcp://host:8786``).
* The tasks are fixed by the campaign (:meth:`Campaign.tasks`, ``task_size`` runs each);
  the ones already in the store are skipped (``--resume``).  A task computes
  :func:`flv_ros.core.montecarlo.run_chunk` on a worker from the campaign, its run
  indices and the vehicle and scenario files' contents, so its result depends on nothing
  else: the same bits whatever the cluster, the worker count or the completion order
  (given the same numpy/scipy builds on the workers).
* The client writes each result to the store when it arrives.  A worker that dies
  mid-task: the scheduler re-runs the task elsewhere (up to
  ``distributed.scheduler.allowed-failures`` deaths).  A task that raises (``retries``
  0: a deterministic error would raise again) is written to ``failures/`` with its runs
  and their seeds, and the others go on.
"""

from __future__ import annotations

import hashlib
import logging
import os
import tempfile
import traceback
import uuid
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from flv_ros.campaign.progress import Progress
from flv_ros.campaign.spec import CampaignSpec
from flv_ros.campaign.store import Store
from flv_ros.core.errors import InputError
from flv_ros.core.montecarlo import Campaign, draw, result_keys, run_chunk

BLAS_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
# A worker's event-loop thread wakes for the statistical profiler (every 10 ms) and the
# tick monitor (20 ms); each wake takes the GIL from the task's thread, which then can wait
# for the OS to run the other thread (long on a loaded machine).  The embedded cluster turns the
# profiler off and ticks once a second (docs/campaigns.md: the same for `dask worker`).
# Dask's nanny also exports MALLOC_TRIM_THRESHOLD_=65536 to its workers; a fixed threshold
# turns off glibc's dynamic mmap threshold, so every batch-sized temporary array (> 128 kB)
# is mmap-ed and page-faulted afresh (+40 % CPU per run, measured in `scripts/bench
# montecarlo`).  The embedded cluster spawns its workers without it.
PRE_SPAWN_ENV = {k: 1 for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")}
WORKER_CONFIG = {"distributed.worker.profile.enabled": False,
                 "distributed.admin.tick.interval": "1s",
                 "distributed.nanny.pre-spawn-environ": PRE_SPAWN_ENV}
CONNECT_TIMEOUT_S = 30


def _materialize(content: bytes | None, kind: str) -> str | None:
    """A worker-local copy of a file shipped by content (cached by its hash)."""
    if content is None:
        return None
    d = Path(tempfile.gettempdir()) / f"flv_ros-campaign-{os.getuid()}"
    d.mkdir(exist_ok=True)
    path = d / f"{kind}-{hashlib.sha256(content).hexdigest()[:16]}.yaml"
    if not path.exists():
        tmp = path.with_name(f".{path.name}.{os.getpid()}")
        tmp.write_bytes(content)
        os.replace(tmp, path)
    return str(path)


def campaign_task(c: Campaign, runs: list[int], vehicle: bytes | None,
                  scenario: bytes | None) -> dict:
    """One task, on a worker: the per-run results of ``runs`` (``run_chunk``)."""
    part = run_chunk(c, runs, _materialize(vehicle, "vehicle"),
                     scenario_path=_materialize(scenario, "scenario"))
    return {"runs": list(runs), **{k: part[k] for k in result_keys(part)}}


@contextmanager
def dask_client(workers: int = 1, scheduler: str | None = None) -> Iterator:
    """A ``distributed.Client``: on ``scheduler``, or on an embedded LocalCluster."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)  # module global: tests set it
        except (OSError, TimeoutError) as exc:
            raise InputError(f"cannot connect to the scheduler ({exc.__class__.__name__}: "
                             f"{exc})".splitlines()[0], source="--scheduler") from None
        try:
            yield client
        finally:
            client.close()
        return
    import dask

    os.environ.update(BLAS_ENV)  # the spawned workers inherit it
    with dask.config.set(WORKER_CONFIG), LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
            scheduler_kwargs={"dashboard": False}, silence_logs=logging.ERROR,
            env=dict(BLAS_ENV)) as cluster, Client(cluster) as client:
        yield client


def seeds_of(c: Campaign, runs: list[int]) -> dict:
    """The seeds that reproduce ``runs``: the campaign seed, the run indices (each run's
    generator is ``default_rng([seed, run, MC_TAG])``) and the runs' noise seeds."""
    return {"campaign_seed": c.seed, "runs": list(runs),
            "noise_seeds": [draw(c.seed, r, c.dispersion)["seed"] for r in runs]}


def run_tasks(client, spec: CampaignSpec, store: Store, progress: Progress | None = None,
              task: Callable = campaign_task) -> dict:
    """Submit the tasks missing from ``store``, store each result as it arrives.

    Returns ``{"computed_runs", "failed", "tasks_per_worker"}``: the runs computed by
    this call, the failure records of the tasks that raised (also in the store) and how
    many tasks each worker address computed."""
    from distributed import as_completed

    c = spec.campaign
    vehicle, scenario = spec.file_bytes()
    todo = [t for t in c.tasks() if not store.has(t)]
    tag = uuid.uuid4().hex[:8]
    futures = {client.submit(task, c, t, vehicle, scenario, retries=0, pure=False,
                             key=f"flv-mc-{tag}-{t[0]:06d}"): t for t in todo}
    computed, failed, per_worker = 0, [], Counter()
    for fut in as_completed(futures):
        t = futures[fut]
        ok = fut.status == "finished"
        if ok:
            for addr in client.who_has(fut).get(fut.key, ()):
                per_worker[addr] += 1
            part = fut.result()
            store.write(part, seeds_of(c, t)["noise_seeds"])
            computed += len(t)
        else:
            exc = fut.exception()
            tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__)[-3:])
            rec = {**seeds_of(c, t), "error": f"{type(exc).__name__}: {exc}",
                   "traceback": tb}
            store.write_failure(t, rec)
            failed.append(rec)
        fut.release()
        if progress is not None:
            progress.update(len(t), failed=not ok)
    return {"computed_runs": computed, "failed": failed,
            "tasks_per_worker": dict(sorted(per_worker.items()))}
