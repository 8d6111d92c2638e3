"""The bare loop of ``scripts/bench graph``: four processes with the graph's shape and no
numerics, the baseline the 4-process lockstep rate is measured against.

The same topics, message types, counts per tick and QoS as the node graph, the three
tick markers included; each node answers a tick as soon as it holds every message of
it, so the rate is that of the transport and rclpy's dispatch alone.

    python -m flv_ros.bench.bare_loop NODE TICKS   # one node (bare_loop() starts all four)
"""

from __future__ import annotations

import subprocess
import sys
import time

from flv_ros.bench.graph import RATE

STALL_S = 30.0  # no tick for this long is a stall (a lost message), s


def bare_node(name: str, n_ticks: int) -> int:
    """One node of the bare loop: same topics, types, counts and QoS; no numerics."""
    import rclpy
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.node import Node
    from rclpy.task import Future
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64MultiArray, Int64MultiArray

    from flv_ros import wire as m
    from flv_ros.ros import messages as msgs
    from flv_ros.ros.qos import clock_qos, loop_qos
    from flv_ros.ros.runner import make_executor

    rclpy.init()
    node = Node(f"bare_{name}")
    q = loop_qos(1000)
    state = {"k": 0, "done": False}
    truth = Float64MultiArray(data=[0.0] * (m.TRUTH_OFFSET + 2 * m.NF_TRUTH))
    est = Float64MultiArray(data=[0.0] * (m.ESTIMATE_OFFSET + 2 * m.NF_ESTIMATE))

    def v3(k: int) -> Vector3Stamped:
        return msgs.planes_stamped(msgs.time_msg(m.tick_to_stamp_ns(k, RATE)), (0.0, 0.0))

    def mark(*values: int) -> Int64MultiArray:  # a tick marker: data[0] = k
        return Int64MultiArray(data=list(values))

    def stamp_key(msg) -> int:
        return m.stamp_ns_to_tick(m.stamp_ns(msg), RATE)

    def mark_key(msg) -> int:
        return int(msg.data[0])

    held: dict[int, list] = {}  # tick -> its messages so far (plant, controller)

    def join(tick, n, answer):  # a subscription callback adding to its tick
        def put(msg) -> None:
            items = held.setdefault(tick(msg), [])
            items.append(msg)
            if len(items) == n:  # every message of the tick: answer
                del held[tick(msg)]
                answer(items)
        return put

    if name == "plant":
        p_truth = node.create_publisher(Float64MultiArray, m.TOPIC_TRUTH, q)
        p_clock = node.create_publisher(Clock, m.TOPIC_CLOCK, clock_qos())
        p_defl = node.create_publisher(Vector3Stamped, m.TOPIC_DEFLECTION, q)

        def tick(k: int) -> None:
            truth.data[1] = float(k)
            p_truth.publish(truth)
            p_clock.publish(msgs.clock_msg(m.tick_to_stamp_ns(k, RATE)))
            p_defl.publish(v3(k))

        def on_cmd(_items) -> None:
            state["k"] += 1
            if state["k"] >= n_ticks:
                state["t1"] = time.perf_counter()
                state["done"] = True
                state["future"].set_result(True)
            else:
                tick(state["k"])

        sub = node.create_subscription(Vector3Stamped, m.TOPIC_COMMAND,
                                       join(stamp_key, 2, on_cmd), q)
        node.create_subscription(Int64MultiArray, m.TOPIC_COMMAND_TICK,
                                 join(mark_key, 2, on_cmd), q)
    elif name == "ins":
        p_rate = node.create_publisher(Vector3Stamped, m.TOPIC_INS_RATE, q)
        p_angle = node.create_publisher(Vector3Stamped, m.TOPIC_INS_ANGLE, q)
        p_tick = node.create_publisher(Int64MultiArray, m.TOPIC_INS_TICK, q)

        def on_truth(msg) -> None:
            k = int(msg.data[1])
            p_rate.publish(v3(k))
            p_angle.publish(v3(k))
            p_tick.publish(mark(k, k, 0))

        sub = node.create_subscription(Float64MultiArray, m.TOPIC_TRUTH, on_truth, q)
    elif name == "estimator":
        p_est = node.create_publisher(Float64MultiArray, m.TOPIC_ESTIMATE, q)
        p_est_mark = node.create_publisher(Int64MultiArray, m.TOPIC_ESTIMATE_TICK, q)

        def on_tick(msg) -> None:
            k = mark_key(msg)
            est.data[0] = m.tick_time(k, RATE)
            p_est.publish(est)
            p_est_mark.publish(mark(k, 0))

        sub = [node.create_subscription(Vector3Stamped, m.TOPIC_INS_RATE, lambda _m: None, q),
               node.create_subscription(Int64MultiArray, m.TOPIC_INS_TICK, on_tick, q)]
    else:
        p_cmd = node.create_publisher(Vector3Stamped, m.TOPIC_COMMAND, q)
        p_cmd_mark = node.create_publisher(Int64MultiArray, m.TOPIC_COMMAND_TICK, q)

        def on_inputs(items) -> None:  # answer with a sample message, as the controller
            cmd = next(x for x in items if isinstance(x, Vector3Stamped))
            p_cmd.publish(cmd)
            p_cmd_mark.publish(mark(stamp_key(cmd), 0))

        def est_key(msg) -> int:
            return m.estimate_tick(msg.data, RATE)

        put = join(stamp_key, 5, on_inputs)
        sub = [node.create_subscription(Vector3Stamped, m.TOPIC_INS_RATE, put, q),
               node.create_subscription(Vector3Stamped, m.TOPIC_INS_ANGLE, put, q),
               node.create_subscription(Int64MultiArray, m.TOPIC_INS_TICK,
                                        join(mark_key, 5, on_inputs), q),
               node.create_subscription(Float64MultiArray, m.TOPIC_ESTIMATE,
                                        join(est_key, 5, on_inputs), q),
               node.create_subscription(Int64MultiArray, m.TOPIC_ESTIMATE_TICK,
                                        join(mark_key, 5, on_inputs), q)]
    if name != "plant":  # the others mimic use_sim_time's /clock subscription
        node.create_subscription(Clock, m.TOPIC_CLOCK, lambda _m: None, 1)
    ex = make_executor("events")
    ex.add_node(node)
    if name == "plant":
        t_end = time.monotonic() + 60
        while time.monotonic() < t_end:  # every loop edge matched
            ex.spin_once(timeout_sec=0.05)
            counts = [node.count_subscribers(t) for t in (m.TOPIC_TRUTH, m.TOPIC_INS_RATE,
                                                           m.TOPIC_INS_ANGLE, m.TOPIC_ESTIMATE,
                                                           m.TOPIC_COMMAND, m.TOPIC_INS_TICK,
                                                           m.TOPIC_ESTIMATE_TICK,
                                                           m.TOPIC_COMMAND_TICK)]
            if (p_truth.get_subscription_count() >= 1 and sub.get_publisher_count() >= 1
                    and counts[1] >= 2 and counts[5] >= 2 and min(counts) >= 1):
                break
        time.sleep(1.0)
        done = Future()
        state["future"] = done
        t0 = time.perf_counter()
        tick(0)
        last = (0, time.monotonic())
        while not state["done"]:  # as run_node spins the graph's nodes
            ex.spin_until_future_complete(done, timeout_sec=0.05)
            if state["k"] != last[0]:
                last = (state["k"], time.monotonic())
            elif time.monotonic() - last[1] > STALL_S:  # a lost message: no answer comes
                print(f"bare loop stalled at tick {state['k']}", flush=True)
                return 1
        print(f"bare ticks/s {n_ticks / (state['t1'] - t0):.1f}", flush=True)
    else:
        try:
            never = Future()
            while rclpy.ok():
                ex.spin_until_future_complete(never, timeout_sec=0.05)
        except Exception:
            pass
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def bare_loop(n_ticks: int) -> float:
    from flv_ros.ros.bringup import clean_shm, shm_files

    before = shm_files()
    cmd = [sys.executable, "-m", "flv_ros.bench.bare_loop"]
    others = [subprocess.Popen(cmd + [n, str(n_ticks)], stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
              for n in ("controller", "estimator", "ins")]
    try:
        try:
            out = subprocess.run(cmd + ["plant", str(n_ticks)], capture_output=True,
                                 text=True, timeout=300).stdout
        except subprocess.TimeoutExpired:
            out = "bare loop timed out"
    finally:
        for p in others:
            p.send_signal(2)
        for p in others:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
        clean_shm(before)
    if "bare ticks/s" not in out:
        print(f"  bare loop failed: {out.strip()[-200:]}", flush=True)
        return float("nan")
    return float(out.split("bare ticks/s")[1].split()[0])


if __name__ == "__main__":
    sys.exit(bare_node(sys.argv[1], int(sys.argv[2])))
