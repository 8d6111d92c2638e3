"""Shared pieces of the campaign tests: the tiny campaign, its reference computed without
Dask, bit-for-bit comparison, and a Dask scheduler + workers started as processes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from flv_ros.core.montecarlo import RESULT_KEYS, Campaign, run_campaign

# 20 runs x 3 s (settle 0.5 s), two designs, tasks of 4 runs: 5 tasks
SCENARIO = str(Path(__file__).resolve().parent / "data" / "campaign_scenario.yaml")
TINY = Campaign(n_runs=20, duration_s=3.0, modes=("none", "proposed"), chunk=4)
TINY_ARGS = ["-n", "20", "--duration", "3", "--modes", "proposed", "--chunk", "4",
             "--scenario", SCENARIO]
DASK = str(Path(sys.executable).parent / "dask")
ENV = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")


def reference() -> dict:
    """The tiny campaign in this process, no Dask (core.montecarlo.run_campaign)."""
    return run_campaign(TINY, scenario_path=SCENARIO)


def assert_identical(res: dict, ref: dict) -> None:
    """Every run exactly once, in order, and every result array equal bit for bit."""
    assert res["runs"] == list(range(TINY.n_runs)) == ref["runs"]
    for k in RESULT_KEYS:
        a, b = np.asarray(res[k]), np.asarray(ref[k])
        assert a.dtype == b.dtype and a.shape == b.shape, k
        assert a.tobytes() == b.tobytes(), k


def start_scheduler(tmp: Path, *, wrap: tuple[str, ...] = (), host: str | None = None
                    ) -> tuple[subprocess.Popen, str]:
    """``dask scheduler --port 0``; returns the process and its address."""
    f = tmp / "scheduler.json"
    cmd = [*wrap, DASK, "scheduler", "--port", "0", "--no-dashboard",
           "--scheduler-file", str(f)]
    if host:
        cmd += ["--host", host]
    with open(tmp / "scheduler.log", "w") as log:
        p = subprocess.Popen(cmd, env=ENV, stdout=subprocess.DEVNULL, stderr=log)
    t0 = time.monotonic()
    while not f.exists():
        if p.poll() is not None or time.monotonic() - t0 > 60:
            raise RuntimeError((tmp / "scheduler.log").read_text()[-2000:])
        time.sleep(0.2)
    return p, json.loads(f.read_text())["address"]


def start_worker(tmp: Path, address: str, name: str, *, wrap: tuple[str, ...] = ()
                 ) -> subprocess.Popen:
    """``dask worker ADDRESS`` without a nanny (killing it kills the worker), 1 thread."""
    cmd = [*wrap, DASK, "worker", address, "--nthreads", "1", "--no-nanny", "--name", name,
           "--no-dashboard"]
    with open(tmp / f"worker-{name}.log", "w") as log:
        return subprocess.Popen(cmd, env=ENV, stdout=subprocess.DEVNULL, stderr=log)


def wait_workers(address: str, n: int, timeout: float = 90.0) -> None:
    from distributed import Client

    with Client(address, timeout=30) as c:
        c.wait_for_workers(n, timeout=timeout)


def stop(*procs: subprocess.Popen) -> None:
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
