"""Foreign input on the graph's topics (issue 7 item 4): a test publisher sends malformed
messages (wrong array length, NaN, stamps from the past and the future, a burst at 10x
the rate) on truth, INS rate, INS tick, estimate and command during a lockstep run, and
well-formed ones stamped with ticks still pending (INS samples, markers, estimates,
commands, the estimator's and the controller's markers) that lack the digest binding
them to the real stream.  Each is rejected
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
N_PENDING = 40  # rate, angle, two INS markers, an estimate, an estimator marker, a command
# and a controller marker stamped with a pending tick, each


def _garbage(node, newest_tick) -> int:
    """Publish every kind of garbage once from ``node`` (counts are module constants)
    once the plant is at ``START_TICK``; ``newest_tick()`` is the plant's tick as last
    seen (stamps of the pending-tick ones).  Returns the tick the garbage started at."""
    from geometry_msgs.msg import Vector3Stamped
    from std_msgs.msg import Float64MultiArray, Int64MultiArray

    from flv_ros import wire as m
    from flv_ros.ros import messages as msgs
    from flv_ros.ros.qos import loop_qos

    q = loop_qos(1000)
    pubs = {t: node.create_publisher(kind, t, q) for t, kind in (
        (m.TOPIC_TRUTH, Float64MultiArray), (m.TOPIC_INS_RATE, Vector3Stamped),
        (m.TOPIC_INS_ANGLE, Vector3Stamped), (m.TOPIC_INS_TICK, Int64MultiArray),
        (m.TOPIC_ESTIMATE, Float64MultiArray), (m.TOPIC_ESTIMATE_TICK, Int64MultiArray),
        (m.TOPIC_COMMAND, Vector3Stamped), (m.TOPIC_COMMAND_TICK, Int64MultiArray))}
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
        msg = msgs.planes_stamped(msgs.time_msg(m.tick_to_stamp_ns(k, RATE)), (y, z))
        msg.vector.x = float(x)
        return msg

    def arr(size, k, fill=0.0):
        d = [fill] * size
        if size > 1:
            d[0], d[1] = m.tick_time(k, RATE), float(k)
        return Float64MultiArray(data=d)

    def mark(*values):
        return Int64MultiArray(data=[int(v) for v in values])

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
        pubs[m.TOPIC_INS_TICK].publish(mark(FAR, 5))                  # shape
        pubs[m.TOPIC_INS_TICK].publish(mark(1, 1, 0))                 # stale
        pubs[m.TOPIC_INS_TICK].publish(mark(FAR, -1, 0))              # future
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
        pubs[m.TOPIC_INS_TICK].publish(mark(k, k, k))                # not the digest
        pubs[m.TOPIC_INS_TICK].publish(mark(k, -1, 0))               # not the digest
        pubs[m.TOPIC_COMMAND].publish(v3(k - 1, y=0.1, z=0.1))       # no marker of it
        pubs[m.TOPIC_COMMAND_TICK].publish(mark(k - 1, 12345))       # vouches for none
        # the controller's pending tick or a later one: locked, plausible; no marker
        pubs[m.TOPIC_ESTIMATE].publish(arr(ne, k - 1, fill=1.0))
        pubs[m.TOPIC_ESTIMATE_TICK].publish(mark(k - 1, 7))          # vouches for none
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

    from flv_ros import wire as m
    from flv_ros.ros.capture import spin_in_thread
    from flv_ros.ros.qos import clock_qos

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
            == 6 * N_EACH + BURST + 6 * N_PENDING
        assert get(plant, "rejected_nonfinite") == N_EACH
        assert sum(get(plant, f"rejected_{r}") for r in late) == 2 * N_EACH + N_PENDING
        assert get(plant, "foreign_markers") == N_PENDING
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
