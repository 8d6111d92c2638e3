"""Replay: the recorded INS stream of a golden bag (and of a bag of layout version 1) into
fresh estimator and controller nodes; their outputs must equal the recorded outputs.

* lockstep replay (tick k+1 only after tick k's command): identical, bit for bit;
* original timing (500 Hz wall clock, real-time nodes): every tick answered; stated
  tolerance (max |diff| over the peak): estimate 1e-12, command 10 % (the real-time
  controller uses the newest estimate it holds, one tick older than in lockstep, so it
  acts at the tracked frequency and engages a mode one tick later).

A bag of layout version 1 carried the sub-band estimate only: today's estimates are
compared on what it carried (``omega_subband``, amplitude, band SNR, lock).
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from flv_ros.bags.reader import read_bag
from flv_ros.testing import ros_procs as T
from flv_ros.testing.golden import golden_path
from tests.helpers_wire import estimate_read_as_v2

pytestmark = pytest.mark.graph
INS = ["/clock", "/flv/ins/rate", "/flv/ins/angle", "/flv/ins/tick"]
OUTPUTS = ["/flv/controller/command", "/flv/estimator/modes"]
# original timing, real-time nodes: the estimator computes the same numbers from the same
# samples; the real-time controller does not wait for the estimate of tick k (it uses
# the newest it holds, normally tick k-1's).  The estimator's tracker takes its first
# locks at the lockstep ticks (on a 0.1 s grid of its own record); the controller sees
# them one estimate later: offline, the estimate 1, 2, 3 or 5 ticks late moves the
# command by 2.0 % of its peak.  (With the first lock in the controller it was 6.4 %
# measured, a lock one tick late engaging a mode one grid step later.)
TOL = {"/flv/estimator/modes": 1e-12, "/flv/controller/command": 0.10}
LEGACY = golden_path("none").parent / "legacy_v1" / "golden_none"  # layout version 1


def _by_tick(td, rate=500.0) -> dict[int, np.ndarray]:
    """Values per tick; estimates in today's layout (tick from t_k; a bag of layout
    version 1 or 0 converted), so a bag of today's layout compares with an older one."""
    from flv_ros import wire as m
    from flv_ros.wire import legacy

    if td.stamp_ns is not None:
        ticks = np.rint(td.stamp_ns * rate / 1e9).astype(int)
        vals = np.column_stack([td.fields["vector.y"], td.fields["vector.z"]])
    else:
        cols = sorted(td.fields, key=lambda c: int(c[5:-1]))
        vals = np.column_stack([td.fields[c] for c in cols])
        if vals.shape[1] == m.ESTIMATE_SIZE:
            ticks = np.array([m.estimate_tick(v, rate) for v in vals])
        else:
            ticks = vals[:, 1].astype(int)
            vals = np.array([legacy.v1_estimate_to_current(v) for v in vals])
    return {int(k): v for k, v in zip(ticks, vals, strict=True)}


def test_legacy_estimates_republished_with_their_markers():
    """No graph: a bag of layout version 1 (tests/data/legacy_v1) is republished in
    today's layout: each estimate with the recorded values (bit for bit) and followed by
    the estimator marker that vouches for it, the INS markers as Int64MultiArray with
    the recorded digests, the commands without their digest and with the controller's
    marker, so today's controller and plant take them."""
    from flv_ros import wire as m
    from flv_ros.ros.replay_node import load_recorded

    old = read_bag(LEGACY).topics
    rec = load_recorded(LEGACY, [m.TOPIC_ESTIMATE, m.TOPIC_INS_TICK, m.TOPIC_COMMAND])
    assert rec.topics[m.TOPIC_INS_TICK][0] == "std_msgs/msg/Int64MultiArray"
    msgs = {t: [rec.data[i] for i in np.flatnonzero(rec.topic_index == rec.names.index(t))]
            for t in rec.names}
    est = np.array([m.f64_from_cdr(raw) for raw in msgs[m.TOPIC_ESTIMATE]])
    marks = np.array([m.i64_from_cdr(raw) for raw in msgs[m.TOPIC_ESTIMATE_TICK]])
    want = _by_tick(old[m.TOPIC_ESTIMATE])
    assert est.shape == (len(want), m.ESTIMATE_SIZE)
    assert est.tobytes() == np.array([want[k] for k in sorted(want)]).tobytes()
    assert [m.estimate_digest_of(int(k), e) for (k, _d), e in zip(marks, est, strict=True)] \
        == marks[:, 1].tolist()
    ins = [m.ins_marker_of(m.i64_from_cdr(raw)) for raw in msgs[m.TOPIC_INS_TICK]]
    assert [z for _k, _s, z in ins] == old[m.TOPIC_INS_TICK].fields["vector.z"].tolist()
    cmds = [m.v3_from_cdr(raw) for raw in msgs[m.TOPIC_COMMAND]]
    cmarks = [m.tick_marker_of(m.i64_from_cdr(raw)) for raw in msgs[m.TOPIC_COMMAND_TICK]]
    assert all(c.x == 0.0 for c in cmds)
    assert [d for _k, d in cmarks] == [m.command_digest(k, (c.y, c.z)) for (k, _d), c in
                                       zip(cmarks, cmds, strict=True)]
    assert [c.y for c in cmds] == old[m.TOPIC_COMMAND].fields["vector.y"].tolist()


@pytest.mark.parametrize("lockstep,legacy", [(True, False), (False, False), (True, True)],
                         ids=["lockstep", "original-timing", "legacy-v1-lockstep"])
def test_replayed_ins_stream_reproduces_outputs(tmp_path, lockstep, legacy):
    from flv_ros.ros.bringup import Graph

    mode = "proposed" if golden_path("proposed").exists() and not legacy else "none"
    golden = LEGACY if legacy else golden_path(mode)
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
        if legacy and topic == "/flv/estimator/modes":  # the quantities version 1 carried
            y = np.array([estimate_read_as_v2(r) for r in y])
        if lockstep:
            assert np.array_equal(x, y), f"{topic}: max |diff| {np.max(np.abs(x - y)):.3e}"
        else:
            rel = np.max(np.abs(x - y)) / max(np.max(np.abs(x)), 1e-300)
            assert rel <= TOL[topic], f"{topic}: relative difference {rel:.3e}"
