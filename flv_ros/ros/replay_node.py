"""``replay``: republish a bag's topics (raw, with the recorded QoS) on the graph.

Two pacings:

* ``original`` timing: message i goes out at ``t0 + (log_i - log_0) / speed`` (wall
  clock), the recorded spacing (a lockstep bag's log times are sim time, so its 500 Hz
  ticks come out 2 ms apart);
* ``lockstep``: the messages are grouped by sample tick (header stamp, ``/clock`` value,
  or the tick in an array message); tick k+1 goes out only once a message of tick k has
  arrived on ``pace_topic`` (default ``/flv/controller/command``): fresh estimator and
  controller nodes fed the recorded INS stream then compute exactly what they computed
  in the recorded run.

A bag of an older layout version (digests inside the physical messages, or none) is
republished in today's layout, with the tick markers today's estimator, controller and
plant check (:func:`flv_ros.bags.upgrade.upgrade`).

Before the first message the replayer waits until every publisher is matched and the
nodes named in ``wait_for`` report ready on ``/diagnostics`` (as the plant does).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rclpy.node import Node

from flv_ros import wire as m
from flv_ros.bags import types
from flv_ros.bags.reader import open_reader
from flv_ros.bags.runinfo import RUN_INFO_TOPIC
from flv_ros.bags.upgrade import Stream, upgrade
from flv_ros.core.errors import InputError
from flv_ros.ros import bag_qos as rosqos


@dataclass
class Recorded:
    """The raw messages of the replayed topics, in log-time order."""

    topics: dict[str, tuple[str, list]]  # topic -> (type, offered qos)
    log_ns: np.ndarray
    topic_index: np.ndarray
    data: list[bytes]
    names: list[str]
    tick: np.ndarray  # sample tick of each message (-1: none)
    rate_hz: float


def _tick_of(topic: str, msgtype: str, raw: bytes, rate_hz: float) -> int:
    if msgtype in ("geometry_msgs/msg/Vector3Stamped", "geometry_msgs/msg/TwistStamped",
                   "rosgraph_msgs/msg/Clock"):
        sec = int.from_bytes(raw[4:8], "little", signed=True)
        nsec = int.from_bytes(raw[8:12], "little")
        return int(round((sec * 1_000_000_000 + nsec) * rate_hz / 1e9))
    if msgtype == "std_msgs/msg/Int64MultiArray":  # the tick markers: data[0] = k
        d = m.i64_from_cdr(raw)
        return int(d[0]) if d is not None and d.size else -1
    if msgtype == "std_msgs/msg/Float64MultiArray":
        d = m.f64_from_cdr(raw)
        if d is None or d.size < 2:
            return -1
        return m.estimate_tick(d, rate_hz) if topic == m.TOPIC_ESTIMATE \
            and d.size == m.ESTIMATE_SIZE else int(d[1])
    return -1


def load_recorded(bag: str | Path, topics: Sequence[str] | None, rate_hz: float | None = None
                  ) -> Recorded:
    """Read the messages to replay (default: every topic but the recorder's own), a bag
    of an older layout rewritten for today's graph (:func:`flv_ros.bags.upgrade.upgrade`).

    Raises
    ------
    InputError
        If a requested topic is not in the bag.
    """
    from flv_ros.bags.reader import read_metadata

    meta = read_metadata(bag)
    rate = rate_hz or float((meta.get("custom_data") or {}).get("flv_ros.rate_hz") or 500.0)
    reader = open_reader(bag)
    try:
        conns = {c.topic: c for c in reader.connections}
        if topics:
            missing = [t for t in topics if t not in conns]
            if missing:
                raise InputError(f"not in the bag: {', '.join(missing)}", source="--topics")
            wanted = list(topics)
        else:
            wanted = [t for t in conns if t not in (RUN_INFO_TOPIC, "/diagnostics")]
        idx = {t: i for i, t in enumerate(wanted)}
        stream = Stream(names=list(wanted), topics={
            t: (types.normalize_type(conns[t].msgtype),
                list(conns[t].ext.offered_qos_profiles)) for t in wanted})
        for c, ts, raw in reader.messages(connections=[conns[t] for t in wanted]):
            stream.log.append(ts)
            stream.ti.append(idx[c.topic])
            stream.data.append(bytes(raw))
    finally:
        reader.close()
    upgrade(bag, stream, rate)
    tick_a = np.array([_tick_of(stream.names[t], stream.topics[stream.names[t]][0], raw, rate)
                       for t, raw in zip(stream.ti, stream.data, strict=True)], dtype=np.int64)
    for i in range(1, len(tick_a)):  # untimed messages go with the tick before them
        if tick_a[i] < 0:
            tick_a[i] = tick_a[i - 1]
    return Recorded(topics=stream.topics, log_ns=np.asarray(stream.log, dtype=np.int64),
                    topic_index=np.asarray(stream.ti), data=stream.data, names=stream.names,
                    tick=tick_a, rate_hz=rate)


class Replayer(Node):
    """Publishes a :class:`Recorded` stream (see the module docstring)."""

    def __init__(self, rec: Recorded, *, depth: int = 1000, pace_topic: str | None = None,
                 wait_for: Sequence[str] = ()) -> None:
        super().__init__("replay")
        self.rec = rec
        self.pubs = []
        for t in rec.names:
            msgtype, qos = rec.topics[t]
            self.pubs.append(self.create_publisher(
                types.message_class(msgtype), t, rosqos.to_publisher_qos(qos, depth=depth)))
        self.answered = -1
        self.pace_sub = None
        if pace_topic:
            self.pace_sub = self.create_subscription(
                Vector3Stamped, pace_topic, self._on_pace, depth)
        self.wait_for = list(wait_for)
        self.peers: dict[str, str] = {}
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 100)
        self.published = 0

    def _on_pace(self, msg: Vector3Stamped) -> None:
        s = msg.header.stamp
        k = int(round((s.sec * 1_000_000_000 + s.nanosec) * self.rec.rate_hz / 1e9))
        self.answered = max(self.answered, k)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name.startswith("flv_ros: "):
                for kv in st.values:
                    if kv.key == "ready":
                        self.peers[st.name[len("flv_ros: "):]] = kv.value

    def ready(self) -> bool:
        if any(p.get_subscription_count() < 1 for p in self.pubs):
            return False
        if self.pace_sub is not None and self.pace_sub.get_publisher_count() < 1:
            return False
        return all(self.peers.get(n) == "true" for n in self.wait_for)


def spin_until(executor, cond, timeout_s: float, *, step: float = 0.01) -> bool:
    """Spin until ``cond()`` holds; False on timeout."""
    t_end = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > t_end:
            return False
        executor.spin_once(timeout_sec=step)
    return True


def replay(node: Replayer, executor, *, lockstep: bool, speed: float = 1.0,
           start_timeout_s: float = 60.0, settle_s: float = 0.5,
           tick_timeout_s: float = 10.0) -> dict[str, float]:
    """Run the replay to the end; returns counts and timing.

    Raises
    ------
    RuntimeError
        If the graph does not come up or a tick is not answered in time (lockstep).
    """
    if not spin_until(executor, node.ready, start_timeout_s):
        raise RuntimeError(f"replay: peers not ready after {start_timeout_s:g} s "
                           f"(wait_for {node.wait_for}: {node.peers})")
    spin_until(executor, lambda: False, settle_s)
    rec = node.rec
    pubs, data, ti = node.pubs, rec.data, rec.topic_index
    t0 = time.perf_counter()
    n = len(data)
    if lockstep:
        order = np.argsort(rec.tick, kind="stable")  # by tick, arrival order within a tick
        ticks = rec.tick[order]
        i = 0
        while i < n:
            k = ticks[i]
            j = i
            while j < n and ticks[j] == k:
                o = order[j]
                pubs[ti[o]].publish(data[o])
                j += 1
            node.published += j - i
            i = j
            if k >= 0 and not spin_until(executor, lambda k=k: node.answered >= k,
                                         tick_timeout_s, step=0.001):
                raise RuntimeError(f"replay: tick {k} not answered on the pace topic within "
                                   f"{tick_timeout_s:g} s")
    else:
        base = rec.log_ns[0] if n else 0
        for i in range(n):
            due = t0 + (rec.log_ns[i] - base) * 1e-9 / speed
            while True:
                delay = due - time.perf_counter()
                if delay <= 0:
                    break
                executor.spin_once(timeout_sec=min(delay, 0.002))
            pubs[ti[i]].publish(data[i])
            node.published += 1
    wall = time.perf_counter() - t0
    from rclpy.duration import Duration

    for p in pubs:
        p.wait_for_all_acked(Duration(seconds=5.0))
    spin_until(executor, lambda: False, 0.3)
    return {"messages": node.published, "wall_s": wall}
