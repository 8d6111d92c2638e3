"""The campaign on Dask clusters: embedded vs a scheduler and workers started as separate
processes, a worker killed mid-campaign, an interrupted client resumed, a task that
fails.  Every result is compared bit for bit with the same campaign computed in this
process without Dask (``core.montecarlo.run_campaign``)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import cloudpickle
import pytest

from flv_ros.campaign.runner import campaign_task, dask_client, run_tasks
from flv_ros.campaign.spec import CampaignSpec
from flv_ros.campaign.store import Store
from flv_ros.tools.cli import main as cli_main
from tests.helpers_campaign import (
    ENV,
    SCENARIO,
    TINY,
    TINY_ARGS,
    assert_identical,
    reference,
    start_scheduler,
    start_worker,
    stop,
    wait_workers,
)

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def ref():
    return reference()


@pytest.fixture
def cluster(tmp_path):
    """A scheduler and two workers (w0, w1), each its own process on localhost."""
    sched, addr = start_scheduler(tmp_path)
    workers = {n: start_worker(tmp_path, addr, n) for n in ("w0", "w1")}
    try:
        wait_workers(addr, 2)
        yield addr, workers
    finally:
        stop(*workers.values(), sched)


def test_embedded_and_separate_cluster_give_identical_results(tmp_path, ref, cluster):
    addr, _ = cluster
    a, b = tmp_path / "embedded", tmp_path / "cluster"
    assert cli_main(["montecarlo", *TINY_ARGS, "--workers", "2", "--out", str(a)]) == 0
    assert cli_main(["montecarlo", *TINY_ARGS, "--scheduler", addr, "--out", str(b)]) == 0
    assert_identical(Store(a).read(), ref)
    assert_identical(Store(b).read(), ref)
    s = json.loads((b / "montecarlo.json").read_text())
    assert s["n_runs"] == 20 and s["computed_runs"] == 20 and s["cluster"] == addr
    assert len(s["tasks_per_worker"]) == 2 and sum(s["tasks_per_worker"].values()) == 5
    assert json.loads((a / "montecarlo.json").read_text())["modes"] == s["modes"]


class _KillOnFirstResult:
    """A progress sink that, at the first stored task, SIGKILLs a worker that is
    executing a task at that moment."""

    def __init__(self, client, workers: dict):
        self.client, self.workers, self.killed = client, workers, None

    def update(self, n: int, *, failed: bool = False) -> None:
        if self.killed is not None:
            return
        busy = {a: ks for a, ks in self.client.processing().items() if ks}
        names = {a: w["name"] for a, w in self.client.scheduler_info()["workers"].items()}
        addr = next(iter(busy))
        self.killed = (names[addr], list(busy[addr]))
        self.workers[names[addr]].kill()


def test_worker_killed_mid_campaign_completes_identically(tmp_path, ref, cluster):
    from distributed import Client

    addr, workers = cluster
    store = Store(tmp_path / "s")
    spec = CampaignSpec(TINY, scenario_path=SCENARIO)
    store.create(spec.identity())
    with Client(addr) as client:
        killer = _KillOnFirstResult(client, workers)
        out = run_tasks(client, spec, store, killer)
    name, keys = killer.killed
    assert workers[name].poll() is not None and keys  # killed while executing a task
    assert out["computed_runs"] == 20 and out["failed"] == []
    # every task stored exactly once; the killed worker may or may not have finished a
    # task before the kill (which worker stores the first task is a race), so only the
    # survivor's count is known to include the re-run of the killed one's task
    per_worker = out["tasks_per_worker"]
    assert sum(per_worker.values()) == 5 and len(per_worker) in (1, 2)
    assert_identical(store.read(), ref)


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _interrupt_after(out, more: int, sig: int, *extra: str) -> int:
    """Start the command-line client on the tiny campaign, send ``sig`` once ``more``
    task files have been added to the store, wait for it; the runs then stored."""
    before = len(list(out.glob("runs/task-*.parquet")))
    cmd = [sys.executable, "-m", "flv_ros.tools.cli", "montecarlo", *TINY_ARGS,
           "--workers", "1", "--out", str(out), *extra]
    # SIGINT at its default in the client: a suite started in the background inherits
    # it ignored, and Python then installs no KeyboardInterrupt handler
    p = subprocess.Popen(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, preexec_fn=_default_sigint)
    t0 = time.monotonic()
    while len(list(out.glob("runs/task-*.parquet"))) < before + more:
        assert p.poll() is None and time.monotonic() - t0 < 300, p.communicate()
        time.sleep(0.05)
    p.send_signal(sig)
    _, err = p.communicate(timeout=120)
    if sig == signal.SIGINT:  # Ctrl-C: the client says what is stored, exit 130
        assert p.returncode == 130 and "continue with --resume" in err, err[-2000:]
    else:
        assert p.returncode == -sig
    return Store(out).stored_runs()


def test_interrupted_client_resumes_only_the_missing_runs(tmp_path, ref):
    """A client killed (SIGKILL) after one task, resumed and interrupted (Ctrl-C) after
    one more, resumed to the end: each resume computes only the missing runs."""
    out = tmp_path / "s"
    killed = _interrupt_after(out, 1, signal.SIGKILL)
    assert 4 <= killed < 20
    stopped = _interrupt_after(out, 1, signal.SIGINT, "--resume")
    assert killed < stopped < 20
    assert cli_main(["montecarlo", *TINY_ARGS, "--workers", "2", "--out", str(out),
                     "--resume"]) == 0
    s = json.loads((out / "montecarlo.json").read_text())
    assert (s["stored_before"], s["computed_runs"]) == (stopped, 20 - stopped)
    assert_identical(Store(out).read(), ref)
    assert not list(out.glob("runs/.*"))  # a temporary file of a killed write is removed
    assert cli_main(["montecarlo", *TINY_ARGS, "--out", str(out), "--resume"]) == 0
    assert json.loads((out / "montecarlo.json").read_text())["computed_runs"] == 0


def _fails_on_run_8(c, runs, vehicle, scenario):
    """The campaign's task, raising (deterministically) for the task holding run 8."""
    if 8 in runs:
        raise FloatingPointError("injected: non-finite modal state")
    return campaign_task(c, runs, vehicle, scenario)


def test_failing_task_is_reported_with_its_seeds_and_the_rest_completes(tmp_path, ref):
    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers lack tests/
    store = Store(tmp_path / "s")
    spec = CampaignSpec(TINY, scenario_path=SCENARIO)
    store.create(spec.identity())
    with dask_client(workers=2) as client:
        out = run_tasks(client, spec, store, task=_fails_on_run_8)
    assert out["computed_runs"] == 16 and len(out["failed"]) == 1
    f = store.failures()[0]
    assert f["runs"] == [8, 9, 10, 11] and f["campaign_seed"] == TINY.seed
    assert f["noise_seeds"] == [ref_seed for ref_seed in _noise_seeds(range(8, 12))]
    assert f["error"] == "FloatingPointError: injected: non-finite modal state"
    res = store.read()
    keep = [i for i in range(20) if not 8 <= i < 12]
    assert res["runs"] == keep
    for k in ("stable", "content", "damping"):
        assert res[k].tobytes() == ref[k][keep].tobytes()
    # the resumed campaign computes the failed task only, and clears its failure
    with dask_client(workers=1) as client:
        again = run_tasks(client, spec, store)
    assert again["computed_runs"] == 4 and store.failures() == []
    assert_identical(store.read(), ref)


def _noise_seeds(runs) -> list[int]:
    from flv_ros.core.montecarlo import draw

    return [draw(TINY.seed, r, TINY.dispersion)["seed"] for r in runs]


def test_unreachable_scheduler_exit_2_nothing_written(tmp_path, capsys, monkeypatch):
    """A scheduler address that does not answer: one line naming --scheduler, exit 2,
    no store written."""
    from flv_ros.campaign import runner

    out = tmp_path / "s"
    monkeypatch.setattr(runner, "CONNECT_TIMEOUT_S", 3)
    assert cli_main(["montecarlo", *TINY_ARGS, "--scheduler", "tcp://127.0.0.1:9",
                     "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--scheduler" in err, err
    assert not (out / "campaign.json").exists()
