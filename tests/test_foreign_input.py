"""Foreign input on the graph's topics (issue 7 item 4): a test publisher sends malformed
messages (wrong array length, NaN, stamps from the past and the future, a burst at 10x
the rate) on truth, INS rate, INS tick, estimate and command during a lockstep run, and
well-formed ones stamped with ticks still pending (INS samples, markers, estimates,
commands) that lack the digest binding them to the real stream.  Each is rejected
before it reaches the core and counted on /diagnostics by reason; the run goes on and
still equals ``simulate()``; the recorded bag still scores.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

pytestmark = pytest.mark.graph
RATE = 500.0
N_EACH = 10  # messages per kind of garbage
BURST = 500  # past-stamped truth and future-stamped rate messages at 10x the rate
FAR = 10**6  # a tick far in the future
START_TICK = 300  # the plant's tick when the intruder starts publishing
N_PENDING = 40  # rate, angle, two markers, an estimate and a command stamped with a
# pending tick, each


def _garbage(node, newest_tick) -> int:
    """Publish every kind of garbage once from ``node`` (counts are module constants)
    once the plant is at ``START_TICK``; ``newest_tick()`` is the plant's tick as last
    seen (stamps of the pending-tick ones).  Returns the tick the garbage started at."""
    from geometry_msgs.msg import Vector3Stamped
    from std_msgs.msg import Float64MultiArray

    from flv_ros.ros import messages as m
    from flv_ros.ros.common import loop_qos

    q = loop_qos(1000)
    pubs = {t: node.create_publisher(kind, t, q) for t, kind in (
        (m.TOPIC_TRUTH, Float64MultiArray), (m.TOPIC_INS_RATE, Vector3Stamped),
        (m.TOPIC_INS_ANGLE, Vector3Stamped), (m.TOPIC_INS_TICK, Vector3Stamped),
        (m.TOPIC_ESTIMATE, Float64MultiArray), (m.TOPIC_COMMAND, Vector3Stamped))}
    # every reader must be matched first (volatile QoS: a reader matched later would miss
    # the garbage): the contract's subscribers, the test's capture and the recorder
    import yaml

    contract = yaml.safe_load((Path(__file__).resolve().parents[1] / "msg_schemas"
                               / "topics.yaml").read_text())
    want = {t["name"]: len(t["subscribers"]) + 2 for t in contract["topics"]}
    t_end = time.monotonic() + 30
    while any(p.get_subscription_count() < want[t] for t, p in pubs.items()):
        if time.monotonic() > t_end:
            raise RuntimeError("readers not matched: " + ", ".join(
                f"{t} {p.get_subscription_count()}/{want[t]}" for t, p in pubs.items()))
        time.sleep(0.02)
    t_end = time.monotonic() + 60
    while newest_tick() < START_TICK and time.monotonic() < t_end:
        time.sleep(0.002)
    at = newest_tick()

    def v3(k, x=0.0, y=0.0, z=0.0):
        msg = m.planes_stamped(m.time_msg(m.tick_to_stamp_ns(k, RATE)), (y, z))
        msg.vector.x = float(x)
        return msg

    def arr(size, k, fill=0.0):
        d = [fill] * size
        if size > 1:
            d[0], d[1] = k / RATE, float(k)
        return Float64MultiArray(data=d)

    nt, ne = m.TRUTH_OFFSET + 2 * m.NF_TRUTH, m.ESTIMATE_OFFSET + 2 * m.NF_ESTIMATE
    nan = float("nan")
    for _ in range(N_EACH):
        pubs[m.TOPIC_TRUTH].publish(arr(5, 1))                        # shape
        bad = arr(nt, 2)
        bad.data[7] = nan
        pubs[m.TOPIC_TRUTH].publish(bad)                              # nonfinite
        pubs[m.TOPIC_TRUTH].publish(arr(nt, 1))                       # stale
        pubs[m.TOPIC_TRUTH].publish(arr(nt, FAR))                     # future
        pubs[m.TOPIC_INS_RATE].publish(v3(3, y=nan, z=nan))           # nonfinite
        pubs[m.TOPIC_INS_RATE].publish(v3(1, y=1.0))                  # stale
        pubs[m.TOPIC_INS_RATE].publish(v3(FAR, y=1.0))                # future
        pubs[m.TOPIC_INS_TICK].publish(v3(FAR, x=0.5))                # shape
        pubs[m.TOPIC_INS_TICK].publish(v3(1, x=1.0, y=1.0))           # stale
        pubs[m.TOPIC_INS_TICK].publish(v3(FAR, x=0.0, y=-1.0))        # future
        pubs[m.TOPIC_ESTIMATE].publish(arr(7, 1))                     # shape
        bad = arr(ne, 2)
        bad.data[5] = nan
        pubs[m.TOPIC_ESTIMATE].publish(bad)                           # nonfinite
        pubs[m.TOPIC_ESTIMATE].publish(arr(ne, 1))                    # stale
        pubs[m.TOPIC_ESTIMATE].publish(arr(ne, FAR))                  # future
        pubs[m.TOPIC_COMMAND].publish(v3(FAR + 1, y=nan, z=nan))      # nonfinite
        pubs[m.TOPIC_COMMAND].publish(v3(1, y=0.5, z=0.5))            # stale
        pubs[m.TOPIC_COMMAND].publish(v3(FAR, y=0.5, z=0.5))          # future
    for i in range(N_PENDING):  # stamped with ticks still to come: they wait beside the
        k = newest_tick() + 1 + i % 4  # INS's samples and markers, never used
        pubs[m.TOPIC_INS_RATE].publish(v3(k, y=1.0, z=1.0))
        pubs[m.TOPIC_INS_ANGLE].publish(v3(k, y=1.0, z=1.0))
        pubs[m.TOPIC_INS_TICK].publish(v3(k, x=1.0, y=k, z=k))       # not the digest
        pubs[m.TOPIC_INS_TICK].publish(v3(k, x=0.0, y=-1.0, z=0.0))  # not the digest
        pubs[m.TOPIC_COMMAND].publish(v3(k - 1, y=0.1, z=0.1))       # no digest
        est = arr(ne, k - 1, fill=1.0)  # the controller's pending tick or a later one:
        est.data[m.ESTIMATE_DIGEST] = float(k)  # locked, plausible; not the digest
        pubs[m.TOPIC_ESTIMATE].publish(est)
        time.sleep(0.002)
    period = 1.0 / (10 * RATE)  # the burst at 10x the graph rate
    t0 = time.perf_counter()
    for i in range(BURST):
        pubs[m.TOPIC_TRUTH].publish(arr(nt, 1))                       # stale
        pubs[m.TOPIC_INS_RATE].publish(v3(FAR + i, y=1.0))            # future
        while time.perf_counter() < t0 + (i + 1) * period:
            pass
    for p in pubs.values():
        p.wait_for_all_acked()
    return at


def intruder_main() -> int:
    """A foreign process (its own DDS participant, as a real intruder would be): follows
    the plant's /clock, publishes the garbage and exits once every reader acknowledged."""
    import rclpy
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    from flv_ros.ros import messages as m
    from flv_ros.ros.capture import spin_in_thread
    from flv_ros.ros.common import clock_qos

    rclpy.init()
    node = Node("intruder")
    now = {"k": 0}

    def on_clock(msg: Clock) -> None:
        now["k"] = m.stamp_ns_to_tick(msg.clock.sec * 10**9 + msg.clock.nanosec, RATE)

    node.create_subscription(Clock, m.TOPIC_CLOCK, on_clock, clock_qos())
    th, stop, executor = spin_in_thread(node)
    try:
        # no publisher before the graph runs: the capture and the recorder must come up
        # on the graph's own publishers (an intruder's would satisfy their readiness)
        t_end = time.monotonic() + 60
        while now["k"] < 1 and time.monotonic() < t_end:
            time.sleep(0.01)
        at = _garbage(node, lambda: now["k"])
        print(f"garbage {at} {now['k']}", flush=True)
    finally:
        stop.set()
        th.join(2)
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _ins_stream(n: int, dropouts=(), latency: int = 0):
    """The INS's messages of ticks 0..n-1 as (topic, msg) in publishing order."""
    from flv_ros.ros import messages as m

    out = []
    for k in range(n):
        if k in dropouts:
            out.append(("tick", m.tick_marker(k, RATE, None)))
            continue
        s = max(k - latency, 0)
        stamp = m.time_msg(m.tick_to_stamp_ns(s, RATE))
        rate = m.planes_stamped(stamp, (0.01 * s, -0.02 * s))
        angle = m.planes_stamped(stamp, (0.1 * s, 0.2 * s))
        out += [("rate", rate), ("angle", angle),
                ("tick", m.tick_marker(k, RATE, s, rate, angle))]
    return out


def _feed(inputs, stream):
    from rclpy.serialization import serialize_message

    for topic, msg in stream:  # serialized, as the nodes' subscriptions deliver them
        {"rate": inputs.on_rate, "angle": inputs.on_angle,
         "tick": inputs.on_marker}[topic](serialize_message(msg))


@pytest.mark.parametrize("angle", [True, False], ids=["controller", "estimator"])
def test_intruder_with_pending_tick_never_paired(angle):
    """No graph: intruders stamped with ticks still pending (same stamp as the INS's next
    samples, forged markers of those ticks, delivered and dropout) arrive before the INS's
    own messages; every tick is still the INS's sample, and every intruder is counted."""
    from flv_ros.ros import messages as m
    from flv_ros.ros.common import TickInputs

    got = {}
    inputs = TickInputs(RATE, lambda k, r, a, _e: got.__setitem__(
        k, None if r is None else (r.y, r.z, a.y if a else None)), angle=angle)
    stream = _ins_stream(40, dropouts=(12, 13), latency=1)
    _feed(inputs, stream[:30])  # ticks 0..9 produced
    assert inputs.last_tick == 9
    n_intruders = 0
    for k in range(10, 16):  # intruders first, for ticks 10..15 (pending)
        stamp = m.time_msg(m.tick_to_stamp_ns(k - 1, RATE))
        fake = m.planes_stamped(stamp, (1.0, 1.0))
        forged = m.tick_marker(k, RATE, k - 1, fake, fake)
        forged.vector.z = float(k)  # a foreign publisher's own count, not the digest
        fake_drop = m.tick_marker(k, RATE, None)
        fake_drop.vector.z += 1.0
        intr = [("rate", fake), ("angle", fake), ("tick", forged)]
        if k <= 12:  # within FUTURE_TICKS of the newest marker held: held as candidates
            intr.append(("tick", fake_drop))
        _feed(inputs, intr)
        n_intruders += 3 + (k <= 12) - (not angle)
    _feed(inputs, stream[30:])
    want = {k: None if k in (12, 13) else (0.01 * max(k - 1, 0), -0.02 * max(k - 1, 0),
                                           0.1 * max(k - 1, 0) if angle else None)
            for k in range(40)}
    assert got == want
    assert inputs.lost == 0
    # the intruders fed to a topic the consumer does not read are not seen at all
    assert sum(inputs.foreign.values()) == n_intruders, inputs.foreign


def test_foreign_estimate_with_pending_tick_never_used():
    """No graph: the controller's lockstep join (``estimate="join"``); before the
    estimator's estimate of each pending tick arrive foreign estimates stamped with it
    (no digest, a digest of other values, the legacy layout); every tick takes the
    estimator's, every intruder is counted, and a second verified estimate of a tick
    already produced is stale."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray

    from flv_ros.ros import messages as m
    from flv_ros.ros.common import TickInputs

    got = {}
    inputs = TickInputs(RATE, lambda k, _r, _a, e: got.__setitem__(k, e), angle=True,
                        estimate="join", estimate_size=m.ESTIMATE_SIZE)

    def estimate(k: int, x: float) -> np.ndarray:
        d = np.full(m.ESTIMATE_SIZE, x)
        d[0], d[1] = m.tick_time(k, RATE), float(k)
        d[m.ESTIMATE_DIGEST] = m.estimate_digest(k, d[0], d[m.ESTIMATE_OFFSET:])
        return d

    def feed_est(d: np.ndarray) -> None:  # serialized, as the subscription delivers it
        if d.size == m.ESTIMATE_SIZE:
            inputs.on_estimate(m.estimate_cdr_of(d))
        else:
            inputs.on_estimate(serialize_message(Float64MultiArray(data=[float(x) for x in d])))

    stream = _ins_stream(30)
    n_intruders = 0
    for k in range(30):
        _feed(inputs, stream[3 * k:3 * k + 3])  # the INS's tick k: waits for the estimate
        if k % 2:
            nodigest = estimate(k, 2.0)
            nodigest[m.ESTIMATE_DIGEST] = float(k)
            other = estimate(k, 3.0)
            other[m.ESTIMATE_OFFSET] = 4.0  # a value the digest was not computed from
            for d in (nodigest, other, np.delete(estimate(k, 5.0), m.ESTIMATE_DIGEST)):
                feed_est(d)
                n_intruders += 1
            assert k not in got
        feed_est(estimate(k, 0.5 + k))
        assert k in got
        if k % 5 == 4:  # a verified duplicate of the tick just produced
            feed_est(estimate(k, 9.0))
            n_intruders += 1
    assert sorted(got) == list(range(30))
    for k, e in got.items():
        assert e.tobytes() == estimate(k, 0.5 + k).tobytes(), k
    assert inputs.lost == 0
    assert sum(inputs.foreign.values()) == n_intruders, inputs.foreign
    assert (inputs.foreign["unverified"], inputs.foreign["shape"], inputs.foreign["stale"]) \
        == (2 * 15, 15, 6)

    # real time (estimate="latest"): the newest estimate that verifies is the one used
    got.clear()
    inputs = TickInputs(RATE, lambda k, _r, _a, e: got.__setitem__(k, e), angle=True,
                        estimate="latest", estimate_size=m.ESTIMATE_SIZE)
    for k in range(10):
        feed_est(estimate(k, 0.5 + k))
        fake = estimate(k + 1, 2.0)
        fake[m.ESTIMATE_DIGEST] += 1.0
        feed_est(fake)
        _feed(inputs, stream[3 * k:3 * k + 3])
    assert [got[k].tobytes() for k in range(10)] == \
        [estimate(k, 0.5 + k).tobytes() for k in range(10)]
    assert inputs.foreign["unverified"] == 10


def test_forged_markers_cannot_stall_or_drop_a_tick():
    """Forged markers of a pending tick whose samples never come do not make the INS's
    tick be given up (MAX_PENDING counts only ticks whose marker verifies)."""
    from flv_ros.ros import messages as m
    from flv_ros.ros.common import MAX_PENDING, TickInputs

    got = []
    inputs = TickInputs(RATE, lambda k, r, a, _e: got.append((k, r is not None)), angle=True)
    stream = _ins_stream(5 + MAX_PENDING)
    _feed(inputs, stream[:15])  # ticks 0..4
    k = 5  # its rate arrives late; forged markers keep arriving meanwhile
    fake = m.planes_stamped(m.time_msg(0), (1.0, 1.0))
    for i in range(2 * MAX_PENDING):  # each within FUTURE_TICKS of the newest held
        forged = m.tick_marker(k + 2 + 2 * i, RATE, k, fake, fake)
        forged.vector.z = 7.0
        _feed(inputs, [("tick", forged)])
    rate5, angle5, tick5 = stream[15:18]
    _feed(inputs, [angle5, tick5])
    assert inputs.last_tick == 4
    assert len(inputs._ticks) > MAX_PENDING
    _feed(inputs, [rate5, *stream[18:]])
    assert got == [(j, True) for j in range(5 + MAX_PENDING)]
    assert inputs.lost == 0


@pytest.mark.parametrize("markers_first", [False, True], ids=["in-order", "markers-first"])
def test_lost_sample_given_up_with_linear_work(markers_first):
    """A tick whose rate message never comes (lost, e.g. around an INS restart) while the
    INS goes on delivering: it is given up once MAX_PENDING later ticks verify, every
    other tick keeps its sample, and the join's work (``_resolve`` evaluations) stays
    linear in the messages, also when the later ticks' markers all arrive before their
    samples.  Before the join remembered its results, the waiting head re-checked every
    later tick against the whole sample queue on every message (measured: 356 / 32 705
    evaluations for these streams; now 206 / 504), and after a real-time INS restart a
    controller was found still busy in that loop 7 s after SIGINT (py-spy), killed by the
    launcher."""
    from flv_ros.ros.common import MAX_PENDING, TickInputs

    got = []
    inputs = TickInputs(RATE, lambda k, r, a, _e: got.append((k, r is not None)), angle=True)
    n = 5 + 3 * MAX_PENDING
    stream = _ins_stream(n)
    lost = 5
    del stream[3 * lost]  # tick 5's rate message
    if markers_first:  # from tick 6 on: every marker, then every sample
        head, tail = stream[:3 * lost + 1], stream[3 * lost + 1:]
        stream = head + [x for x in tail if x[0] == "tick"] + [x for x in tail if x[0] != "tick"]
    _feed(inputs, stream)
    assert sorted(got) == [(k, k != lost) for k in range(n)]
    assert inputs.lost == 1
    assert inputs.resolve_calls <= 3 * len(stream), inputs.resolve_calls


def test_foreign_input_rejected_counted_run_goes_on(ros_domain, tmp_path):
    from flv_ros.core.closed_loop import simulate
    from flv_ros.core.scenario import load_scenario
    from flv_ros.core.vehicle import load_vehicle
    from flv_ros.tools.launch_cmd import launch

    duration, mode = 5.0, "proposed"

    # the intruder starts with the graph and strikes once the plant is at START_TICK
    intruder = subprocess.Popen([sys.executable, __file__], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True,
                                cwd=Path(__file__).resolve().parents[1])

    import importlib.util

    bag = tmp_path / "bag" if importlib.util.find_spec("flv_ros.ros.recorder_node") else None
    try:
        res = launch(timing="lockstep", duration=duration, vibration_control=mode, echo=False,
                     capture=True, bag=str(bag) if bag else None)
        out, err = intruder.communicate(timeout=60)
    finally:
        if intruder.poll() is None:
            intruder.kill()
            intruder.wait()
    try:
        assert res["status"] == 0, res.get("error")
        assert intruder.returncode == 0, err[-3000:]
        n = int(duration * RATE)
        at, done = (int(w) for w in out.split()[1:3])
        assert at >= START_TICK and done < n - 200, out  # the garbage went out mid-run
        h = res["capture"].health
        ins, est, ctl, plant = h["ins"], h["estimator"], h["controller"], h["plant"]
        get = lambda d, k: int(d.get(k, "0"))  # noqa: E731
        assert [get(ins, f"rejected_{r}") for r in ("shape", "nonfinite", "stale", "future")] \
            == [N_EACH, N_EACH, N_EACH + BURST, N_EACH]
        # the pending-tick intruders count as stale, future or unverified depending on
        # when they arrive (before the INS's messages of their tick, or after)
        late = ("stale", "future", "unverified")
        assert [get(est, f"foreign_{r}") for r in ("shape", "nonfinite")] == [N_EACH, N_EACH]
        assert sum(get(est, f"foreign_{r}") for r in late) \
            == 4 * N_EACH + BURST + 3 * N_PENDING
        assert [get(ctl, f"foreign_{r}") for r in ("shape", "nonfinite")] \
            == [2 * N_EACH, 2 * N_EACH]
        assert sum(get(ctl, f"foreign_{r}") for r in late) \
            == 6 * N_EACH + BURST + 5 * N_PENDING
        assert get(plant, "rejected_nonfinite") == N_EACH
        assert sum(get(plant, f"rejected_{r}") for r in late) == 2 * N_EACH + N_PENDING
        # none of it reached the core: the run is still the offline one
        v = load_vehicle()
        sc = load_scenario(vehicle=v)
        got = res["capture"].result(sc, mode)
        ref = simulate(v, sc, mode=mode, duration=duration, with_estimator=True)
        for name in ("command", "delta", "ins_rate", "omega_hat"):
            assert np.array_equal(getattr(got, name), getattr(ref, name)), name
        assert res.get("recorder_rc", 0) == 0
        if bag is not None:  # the recorded bag (garbage included) still scores
            from flv_ros.bags.result import load_run
            from flv_ros.tools.summary import summarize

            run = load_run(str(bag))
            s = summarize(run.result, sc)
            assert s["stable"]
    finally:
        import rclpy

        if res.get("capture") is not None:
            res["capture"].destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    sys.exit(intruder_main())
