"""``scripts/bench recorder``: recorder CPU at 500 Hz, bag bytes per simulated second,
``flv-ros bag metrics`` on a 60 s bag.

1. Recorder CPU: the synthetic publisher (:mod:`flv_ros.testing.synthetic`) at 500 Hz in
   real time on 10 topics (the graph's count) and on 17; the recorder's CPU time
   (``/proc``) over the publishing span, as % of one core, and lost messages.
2. A lockstep graph run of ``--seconds`` (default 60) simulated seconds recorded by the
   recorder (mcap, no compression): bytes per simulated second, messages lost, the
   recorder's CPU, and the time ``flv-ros bag metrics`` takes on that bag.  The golden
   bags' (zstd) bytes per simulated second are printed next to it.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path


def _cpu_s(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        parts = f.read().rsplit(")", 1)[1].split()
    return (int(parts[11]) + int(parts[12])) / os.sysconf("SC_CLK_TCK")


def _bag_size(bag: Path) -> int:
    return sum(f.stat().st_size for f in bag.iterdir() if f.suffix in (".mcap", ".db3"))


def bench_synthetic(tmp: Path, *, extra: int, seconds: float) -> dict:
    import json
    import subprocess
    import sys

    from flv_ros.testing import ros_procs as T

    env = T.ros_env(T.new_domain_id(), shm=True)
    bag = tmp / f"syn{extra}"
    log = tmp / f"syn{extra}.log"
    rec = T.start_recorder(bag, env=env, params={"record_all": True}, log=log)
    assert T.wait_for_log(log, "recording", 30), log.read_text()
    pub = subprocess.Popen([sys.executable, "-m", "flv_ros.testing.synthetic", "--duration",
                            str(seconds), "--extra", str(extra)], env=env, cwd=T.ROOT,
                           stdout=subprocess.PIPE, text=True)
    time.sleep(1.0)  # matching + the publisher's 0.3 s settle
    c0, t0 = _cpu_s(rec.pid), time.perf_counter()
    out, _ = pub.communicate(timeout=seconds + 120)
    c1, t1 = _cpu_s(rec.pid), time.perf_counter()
    rc = T.stop(rec, signal.SIGINT)
    report = json.loads(out.strip().splitlines()[-1])
    from flv_ros.bags.reader import read_bag

    data = read_bag(bag)
    lost = sum(n - len(data.topics[t]) for t, n in report["counts"].items())
    total = sum(report["counts"].values())
    return {"topics": extra + 3, "cpu_pct": 100 * (c1 - c0) / (t1 - t0), "lost": lost,
            "messages": total, "rc": rc}


def bench_graph(tmp: Path, *, seconds: float) -> dict:
    from flv_ros.bags.result import load_run
    from flv_ros.ros.record_run import record_graph_run
    from flv_ros.testing import ros_procs as T

    bag = tmp / "graph60"
    env = T.ros_env(T.new_domain_id(), shm=True)
    out = record_graph_run(bag, duration_s=seconds, vibration_control="none", env=env,
                           log_dir=tmp / "graph_logs")
    t0 = time.perf_counter()
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "flv_ros.tools.cli", "bag", "metrics",
                           str(bag)], capture_output=True, text=True, env=env, cwd=T.ROOT)
    t_cli = time.perf_counter() - t0
    t0 = time.perf_counter()
    run = load_run(str(bag))
    from flv_ros.tools.summary import summarize

    summarize(run.result, run.scenario)
    t_inproc = time.perf_counter() - t0
    n = len(run.result.t)
    return {"seconds": seconds, "ticks": n, "complete": n == int(round(seconds * 500)),
            "bytes_per_sim_s": _bag_size(bag) / seconds, "run_wall_s": out.get("run_wall_s"),
            "metrics_cli_s": t_cli, "metrics_inproc_s": t_inproc, "metrics_rc": proc.returncode}


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench recorder")
    ap.add_argument("--seconds", type=float, default=60.0, help="graph run, simulated s")
    ap.add_argument("--cpu-seconds", type=float, default=10.0, help="synthetic run, s")
    a = ap.parse_args(list(argv or []))
    tmp = Path(tempfile.mkdtemp(prefix="flv_bench_rec_"))
    try:
        for extra in (7, 14):
            r = bench_synthetic(tmp, extra=extra, seconds=a.cpu_seconds)
            print(f"recorder, 500 Hz real time, {r['topics']} topics ({r['topics'] * 500} msg/s)"
                  f": CPU {r['cpu_pct']:.1f} % of one core, lost {r['lost']} of "
                  f"{r['messages']}", flush=True)
        from flv_ros.testing.golden import DURATION_S, golden_path

        for mode in ("none", "proposed"):
            g = golden_path(mode)
            if g.exists():
                print(f"golden bag {mode} (zstd chunks): {_bag_size(g) / DURATION_S / 1e3:.1f} "
                      f"kB per simulated s", flush=True)
        r = bench_graph(tmp, seconds=a.seconds)
        print(f"graph lockstep {r['seconds']:g} s recorded: {r['ticks']} ticks "
              f"({'complete' if r['complete'] else 'INCOMPLETE'}), "
              f"{r['bytes_per_sim_s'] / 1e3:.1f} kB per simulated s (mcap, uncompressed), "
              f"run wall {r['run_wall_s']:.1f} s", flush=True)
        print(f"flv-ros bag metrics on the {r['seconds']:g} s bag: {r['metrics_cli_s']:.2f} s "
              f"(command, incl. start-up), {r['metrics_inproc_s']:.2f} s in process",
              flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0
