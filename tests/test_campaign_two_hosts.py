"""A campaign across two "hosts": two network namespaces joined by a veth pair
(tests/helpers_netns.py, as the graph's two-hosts test).  The scheduler, one worker and
the client (``flv-ros montecarlo --scheduler``) in namespace a (10.78.0.1), a second
worker in namespace b (10.78.0.2): both compute tasks, and the store equals the campaign
computed in this process without Dask, bit for bit.  Skipped with the reason when not
root or without iproute2."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from flv_ros.campaign.store import Store
from tests.helpers_campaign import (
    ENV,
    TINY_ARGS,
    assert_identical,
    reference,
    start_scheduler,
    start_worker,
    stop,
)
from tests.helpers_netns import namespace_pair_or_skip

pytestmark = pytest.mark.slow


@pytest.fixture
def namespaces():
    yield from namespace_pair_or_skip("fmc", "10.78.0")


def _in(ns: str) -> tuple[str, ...]:
    return ("ip", "netns", "exec", ns)


def test_scheduler_in_one_namespace_workers_in_both_identical(namespaces, tmp_path):
    a, b = namespaces
    sched, addr = start_scheduler(tmp_path, wrap=_in(a), host="10.78.0.1")
    workers = [start_worker(tmp_path, addr, "wa", wrap=_in(a)),
               start_worker(tmp_path, addr, "wb", wrap=_in(b))]
    try:
        wait = ("from distributed import Client; "
                f"Client({addr!r}, timeout=60).wait_for_workers(2, timeout=120)")
        subprocess.run([*_in(a), sys.executable, "-c", wait], env=ENV, check=True,
                       timeout=200)
        out = tmp_path / "s"
        p = subprocess.run([*_in(a), sys.executable, "-m", "flv_ros.tools.cli", "montecarlo",
                            *TINY_ARGS, "--scheduler", addr, "--out", str(out)],
                           env=ENV, capture_output=True, text=True, timeout=600)
        assert p.returncode == 0, p.stderr[-3000:]
    finally:
        stop(*workers, sched)
    s = json.loads((out / "montecarlo.json").read_text())
    hosts = {w.split("//")[1].split(":")[0] for w in s["tasks_per_worker"]}
    assert hosts == {"10.78.0.1", "10.78.0.2"}, s["tasks_per_worker"]
    assert_identical(Store(out).read(), reference())
