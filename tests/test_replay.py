"""Replay: the recorded INS stream of a golden bag into fresh estimator and controller
nodes; their outputs must equal the recorded outputs.

* lockstep replay (tick k+1 only after tick k's command): identical, bit for bit;
* original timing (500 Hz wall clock, real-time nodes): every tick answered; stated
  tolerance (max |diff| over the peak): estimate 1e-12, command 10 % (the real-time
  controller uses the newest estimate it holds, one tick older than in lockstep, and the
  proposed control takes its first-lock decisions on a 0.1 s grid: a lock seen one tick
  later can engage a mode one grid step later).
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from flv_ros.bags.reader import read_bag
from flv_ros.testing import ros_procs as T
from flv_ros.testing.golden import golden_path

pytestmark = pytest.mark.graph
INS = ["/clock", "/flv/ins/rate", "/flv/ins/angle", "/flv/ins/tick"]
OUTPUTS = ["/flv/controller/command", "/flv/estimator/modes"]
# original timing, real-time nodes: the estimator computes the same numbers from the same
# samples; the real-time controller does not wait for the estimate of tick k (it uses
# the newest it holds, normally tick k-1's).  The proposed control's first-lock decisions
# are taken on a 0.1 s grid of its record (vibration.ProposedDesign.refine_every_s), so
# a lock that starts within a tick of a grid point can engage that mode one grid step
# later: measured 6.4 % of the peak command (one-tick lag offline: 2.1 %, a single tick);
# before the first-lock refinement it was < 2 %.
TOL = {"/flv/estimator/modes": 1e-12, "/flv/controller/command": 0.10}


def _by_tick(td, rate=500.0) -> dict[int, np.ndarray]:
    """Values per tick; estimates without their digest (data[2], checked), so a bag of
    the current layout compares with one recorded before the digest."""
    from flv_ros import wire as m

    if td.stamp_ns is not None:
        ticks = np.rint(td.stamp_ns * rate / 1e9).astype(int)
        vals = np.column_stack([td.fields["vector.y"], td.fields["vector.z"]])
    else:
        cols = sorted(td.fields, key=lambda c: int(c[5:-1]))
        vals = np.column_stack([td.fields[c] for c in cols])
        ticks = vals[:, 1].astype(int)
        if td.name == m.TOPIC_ESTIMATE and vals.shape[1] == m.ESTIMATE_SIZE:
            assert all(m.estimate_verifies(v) for v in vals), "estimate without its digest"
            vals = np.delete(vals, m.ESTIMATE_DIGEST, axis=1)
    return {int(k): v for k, v in zip(ticks, vals, strict=True)}


def test_legacy_estimates_republished_with_their_digest():
    """No graph: a bag recorded before the estimate digest (the golden bags) is
    republished in the current layout, each estimate with its digest and the recorded
    values, so today's controller takes it."""
    from flv_ros import wire as m
    from flv_ros.ros.replay_node import load_recorded

    mode = "proposed" if golden_path("proposed").exists() else "none"
    golden = golden_path(mode)
    old = read_bag(golden).topics[m.TOPIC_ESTIMATE]
    width = len([c for c in old.fields if c.startswith("data[")])
    rec = load_recorded(golden, [m.TOPIC_ESTIMATE])
    got = np.array([m.f64_from_cdr(raw) for raw in rec.data])
    assert got.shape == (len(old), m.ESTIMATE_SIZE)
    assert all(m.estimate_verifies(d) for d in got)
    assert np.array_equal(rec.tick, got[:, 1].astype(int))
    want = np.column_stack([old.fields[f"data[{i}]"] for i in range(width)])
    if width == m.LEGACY_ESTIMATE_SIZE:
        got = np.delete(got, m.ESTIMATE_DIGEST, axis=1)
    assert got.tobytes() == want.tobytes()


@pytest.mark.parametrize("lockstep", [True, False], ids=["lockstep", "original-timing"])
def test_replayed_ins_stream_reproduces_outputs(tmp_path, lockstep):
    from flv_ros.ros.bringup import Graph

    mode = "proposed" if golden_path("proposed").exists() else "none"
    golden = golden_path(mode)
    env = T.ros_env(T.new_domain_id())
    timing = "lockstep" if lockstep else "real-time"
    graph = Graph(timing=timing, vibration_control=mode, log_dir=tmp_path / "logs", env=env,
                  nodes=("controller", "estimator"))
    bag = tmp_path / "replayed"
    log = tmp_path / "recorder.log"
    rec = T.start_recorder(bag, env=env, log=log, params={
        "topics": ",".join(["/flv/ins/rate", *OUTPUTS]), "timing": timing})
    try:
        graph.start()
        topics = INS if lockstep else INS[1:]  # real-time nodes do not read /clock
        cmd = [sys.executable, "-m", "flv_ros.tools.cli", "replay", str(golden), "--topics",
               *topics, "--wait-for", "estimator,controller,recorder"]
        if lockstep:
            cmd.append("--lockstep")
        out = subprocess.run(cmd, env=env, cwd=T.ROOT, capture_output=True, text=True,
                             timeout=180)
        assert out.returncode == 0, out.stderr[-3000:]
    finally:
        graph.stop()
        rc = T.stop(rec)
    assert rc == 0, log.read_text()
    old, new = read_bag(golden), read_bag(bag)
    for topic in OUTPUTS:
        a, b = _by_tick(old.topics[topic]), _by_tick(new.topics[topic])
        assert set(a) <= set(b), f"{topic}: {len(set(a) - set(b))} ticks not answered"
        # after the stream ends a real-time controller's watchdog may go on (fallback)
        assert all(k > max(a) for k in set(b) - set(a)), f"{topic}: unexpected ticks"
        x = np.array([a[k] for k in sorted(a)])
        y = np.array([b[k] for k in sorted(a)])
        if lockstep:
            assert np.array_equal(x, y), f"{topic}: max |diff| {np.max(np.abs(x - y)):.3e}"
        else:
            rel = np.max(np.abs(x - y)) / max(np.max(np.abs(x)), 1e-300)
            assert rel <= TOL[topic], f"{topic}: relative difference {rel:.3e}"
