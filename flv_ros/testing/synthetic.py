"""A synthetic publisher for recorder tests and benchmarks (no numerics, no plant).

``python -m flv_ros.testing.synthetic --rate 500 --duration 10 --extra 14`` publishes, every
tick k (stamp k / rate), ``/clock``, ``/flv/ins/rate`` and ``/flv/controller/command``
(``geometry_msgs/Vector3Stamped``, y = pitch, z = yaw, values derived from k) and
``--extra`` more ``/flv/synthetic/tN`` topics (``TwistStamped``), reliable keep-last
``--depth``.  It waits until ``--subscribers`` subscriptions match every topic, publishes
on a steady timer (or ``--burst``: as fast as possible), waits for the acknowledgements,
and prints a JSON line with the counts published per topic.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence

import rclpy
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

FIXED = ("/flv/ins/rate", "/flv/controller/command")


def values(k: int) -> tuple[float, float]:
    """The (pitch, yaw) values of tick ``k`` on the fixed topics."""
    return math.sin(0.01 * k), math.cos(0.013 * k)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="flv_ros.testing.synthetic")
    ap.add_argument("--rate", type=float, default=500.0)
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--extra", type=int, default=0)
    ap.add_argument("--depth", type=int, default=1000)
    ap.add_argument("--subscribers", type=int, default=1)
    ap.add_argument("--burst", action="store_true")
    ap.add_argument("--timeout", type=float, default=30.0)
    a = ap.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node("synthetic_publisher")
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=a.depth,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    clock_pub = node.create_publisher(Clock, "/clock", qos)
    fixed = [node.create_publisher(Vector3Stamped, t, qos) for t in FIXED]
    extra = [node.create_publisher(TwistStamped, f"/flv/synthetic/t{i}", qos)
             for i in range(a.extra)]
    pubs = [clock_pub, *fixed, *extra]
    t0 = time.monotonic()
    while any(p.get_subscription_count() < a.subscribers for p in pubs):
        rclpy.spin_once(node, timeout_sec=0.05)
        if time.monotonic() - t0 > a.timeout:
            print("synthetic: subscribers did not match", file=sys.stderr)
            return 3
    time.sleep(0.3)
    n = int(round(a.duration * a.rate))
    period = 1.0 / a.rate
    start = time.perf_counter()
    v = Vector3Stamped()
    v.header.frame_id = "flv_body"
    tw = TwistStamped()
    tw.header.frame_id = "flv_body"
    c = Clock()
    for k in range(n):
        if not a.burst:
            delay = start + k * period - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        ns = int(round(k * 1e9 / a.rate))
        sec, nsec = divmod(ns, 1_000_000_000)
        c.clock.sec, c.clock.nanosec = sec, nsec
        clock_pub.publish(c)
        p, y = values(k)
        v.header.stamp.sec, v.header.stamp.nanosec = sec, nsec
        v.vector.y, v.vector.z = p, y
        for pub in fixed:
            pub.publish(v)
        tw.header.stamp.sec, tw.header.stamp.nanosec = sec, nsec
        tw.twist.linear.x = float(k)
        for pub in extra:
            pub.publish(tw)
    wall = time.perf_counter() - start
    for pub in pubs:
        pub.wait_for_all_acked(Duration(seconds=5.0))
    counts = {"/clock": n, **{t: n for t in FIXED},
              **{f"/flv/synthetic/t{i}": n for i in range(a.extra)}}
    print(json.dumps({"counts": counts, "wall_s": wall}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
