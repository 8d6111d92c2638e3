"""In-process capture of the graph's sample topics (for bring-up, tests and benchmarks).

:class:`Capture` is a small node that subscribes to every sample topic of the contract
as ``ros2 topic echo`` would (same types, same QoS), keeps every message's values and
arrival time, and reports ready on ``/diagnostics`` as ``flv_ros: capture`` so the plant
can wait for it before tick 0 (plant parameter ``wait_for``).  :meth:`Capture.result`
turns a lockstep capture into a :class:`flv_ros.core.closed_loop.SimResult`, the object
the offline loop returns, so the graph and ``flv-ros sim`` are scored by the same code.

This is not the recorder (``recorder`` node, bags): it holds everything in memory.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, Int64MultiArray

from flv_ros import wire as m
from flv_ros.core.closed_loop import SimResult
from flv_ros.core.ins import bending_rate
from flv_ros.core.scenario import Scenario
from flv_ros.ros.health import diagnostic_values
from flv_ros.ros.node_base import FlvNode
from flv_ros.ros.params import ParamSpec
from flv_ros.ros.qos import diagnostics_qos, loop_qos

CAPTURED = (
    (m.TOPIC_TRUTH, Float64MultiArray),
    (m.TOPIC_DEFLECTION, Vector3Stamped),
    (m.TOPIC_INS_RATE, Vector3Stamped),
    (m.TOPIC_INS_ANGLE, Vector3Stamped),
    (m.TOPIC_ESTIMATE, Float64MultiArray),
    (m.TOPIC_ESTIMATE_TICK, Int64MultiArray),
    (m.TOPIC_COMMAND, Vector3Stamped),
    (m.TOPIC_COMMAND_TICK, Int64MultiArray),
    (m.TOPIC_INS_TICK, Int64MultiArray),
    (m.TOPIC_FREQUENCY_IN_USE, Float64MultiArray),
)
MARKERS = (m.TOPIC_INS_TICK, m.TOPIC_ESTIMATE_TICK, m.TOPIC_COMMAND_TICK)  # data[0] = k
GUARD_REASONS = ("missing", "nonfinite", "stale", "future", "shape")


class Capture(FlvNode):
    """Subscribe to the sample topics and keep (arrival time, tick, values) per message."""

    def __init__(self, name: str = "capture", *, topics: Sequence[str] | None = None,
                 rate_hz: float = 500.0, qos_depth: int = 1000, **kwargs: Any):
        super().__init__(name, **kwargs)
        self.params = {"rate_hz": float(rate_hz), "timing": "capture",
                       "qos_depth": int(qos_depth)}
        wanted = set(topics) if topics is not None else {t for t, _ in CAPTURED}
        self.data: dict[str, list] = {}
        self.arrival: dict[str, list] = {}
        self.lock = threading.Lock()
        subs = []
        for topic, kind in CAPTURED:
            if topic not in wanted:
                continue
            self.data[topic] = []
            self.arrival[topic] = []
            subs.append(self.create_subscription(
                kind, topic, self._make_cb(topic, kind), loop_qos(qos_depth), raw=True))
        self.track_inputs(subs)
        self.health: dict[str, dict[str, str]] = {}  # latest report per node
        self.health_log: dict[str, list[dict[str, str]]] = {}  # every report, in order
        self.create_subscription(DiagnosticArray, m.TOPIC_DIAGNOSTICS, self._on_diag,
                                 diagnostics_qos())
        self.start_health()

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name.startswith("flv_ros: "):
                node, values = st.name[len("flv_ros: "):], diagnostic_values(st)
                self.health[node] = values
                self.health_log.setdefault(node, []).append(values)

    def configure(self) -> None:  # configured in __init__ (not started by run_node)
        pass

    def _make_cb(self, topic: str, kind: type):
        """Raw callback of ``topic``: decoded by the wire codecs (cheaper than rclpy's
        deserialization, and a local reader of the composed graph's in-process bus);
        a message that is not of the topic's type is not kept."""
        data, arrival = self.data[topic], self.arrival[topic]
        clock = time.perf_counter
        if kind in (Float64MultiArray, Int64MultiArray):
            decode = m.f64_from_cdr if kind is Float64MultiArray else m.i64_from_cdr

            def cb(raw: bytes) -> None:
                t = clock()
                d = decode(raw)
                if d is not None:
                    arrival.append(t)
                    data.append(np.array(d))
        else:
            def cb(raw: bytes) -> None:
                t = clock()
                v = m.v3_from_cdr(raw)
                if v is not None:
                    arrival.append(t)
                    data.append((v.ns, v.y, v.z, v.x))
        return cb

    def counts(self) -> dict[str, int]:
        return {t: len(v) for t, v in self.data.items()}

    # ------------------------------------------------------------ conversion
    def stamps_ns(self, topic: str) -> np.ndarray:
        """Stamps (ns) of every captured message of a topic, in arrival order."""
        rows = self.data[topic]
        if topic in (m.TOPIC_TRUTH, m.TOPIC_FREQUENCY_IN_USE, m.TOPIC_ESTIMATE, *MARKERS):
            return np.array([m.tick_to_stamp_ns(self._tick(topic, r), self.rate_hz)
                             for r in rows], dtype=np.int64)
        return np.array([r[0] for r in rows], dtype=np.int64)

    def _tick(self, topic: str, row: np.ndarray) -> int:
        """Tick of an array message: data[1] (truth, frequencies), data[0] (markers), or
        the estimate's time."""
        if topic == m.TOPIC_ESTIMATE:
            return m.estimate_tick(row, self.rate_hz)
        return int(row[0] if topic in MARKERS else row[1])

    def _markers(self, topic: str) -> np.ndarray:
        """(m, 2) ``[k, digest]`` rows of the estimator's or the controller's markers."""
        return m.marker_rows(self.data.get(topic, []), m.TICK_MARKER_SIZE)

    def pairs(self, topic: str) -> np.ndarray:
        """(n, 2) pitch/yaw values of a ``y = pitch, z = yaw`` topic."""
        return np.array([(r[1], r[2]) for r in self.data[topic]], dtype=float).reshape(-1, 2)

    def per_tick(self, topic: str, n: int) -> np.ndarray:
        """(n, 2) pitch/yaw of a topic stamped with its tick (command, deflection); NaN
        where tick k has no message.  Commands by the plant's rule: the first of tick k
        whose digest a controller marker of k carries."""
        out = np.full((n, 2), np.nan)
        rows = self.data.get(topic, [])
        ks = [m.stamp_ns_to_tick(r[0], self.rate_hz) for r in rows]
        ok = np.ones(len(rows), dtype=bool)
        if topic == m.TOPIC_COMMAND:
            ok = m.verified_by_markers(
                ks, [m.command_digest(k, (r[1], r[2])) for k, r in zip(ks, rows, strict=True)],
                self._markers(m.TOPIC_COMMAND_TICK))
        for k, r, good in zip(ks, rows, ok, strict=True):
            if good and 0 <= k < n and np.isnan(out[k, 0]):  # the first one per tick
                out[k] = (r[1], r[2])
        return out

    def sequence(self, topic: str, size: int) -> np.ndarray:
        """Rows of an array topic that form the tick sequence 0, 1, 2, ... (well-formed,
        finite, each the next tick): foreign messages on the topic are left out."""
        rows = []
        for r in self.data.get(topic, []):
            if r.size == size and np.all(np.isfinite(r)) and r[1] == len(rows):
                rows.append(r)
        return np.array(rows).reshape(-1, size)

    def estimates(self, n: int) -> np.ndarray | None:
        """(n, ESTIMATE_SIZE) estimates of ticks 0..n-1 by the controller's rule (the
        first of tick k whose digest an estimator marker of k carries); None if a tick
        has none."""
        rows = [r for r in self.data.get(m.TOPIC_ESTIMATE, [])
                if not m.estimate_problem(r, self.rate_hz)]
        ks = [m.estimate_tick(r, self.rate_hz) for r in rows]
        ok = m.verified_by_markers(ks, [m.estimate_digest_of(k, r) for k, r in
                                        zip(ks, rows, strict=True)],
                                   self._markers(m.TOPIC_ESTIMATE_TICK))
        out = np.full((n, m.ESTIMATE_SIZE), np.nan)
        for k, r, good in zip(ks, rows, ok, strict=True):
            if good and 0 <= k < n and np.isnan(out[k, 0]):
                out[k] = r
        return None if np.isnan(out[:, 0]).any() else out

    def ins_per_tick(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(rate, angle) the INS delivered at each tick, by its markers and their digests
        (NaN: none), as the graph's consumers pair them."""
        rate, angle = np.full((n, 2), np.nan), np.full((n, 2), np.nan)
        if not self.data.get(m.TOPIC_INS_TICK):
            r, a = self.pairs(m.TOPIC_INS_RATE)[:n], self.pairs(m.TOPIC_INS_ANGLE)[:n]
            rate[:len(r)], angle[:len(a)] = r, a
            return rate, angle
        mk = m.marker_rows(self.data[m.TOPIC_INS_TICK], m.INS_MARKER_SIZE)
        r, a = self.data[m.TOPIC_INS_RATE], self.data[m.TOPIC_INS_ANGLE]
        return m.pair_ins_by_markers(
            mk[:, 0], (mk[:, 1] >= 0).astype(float), mk[:, 1],
            [m.stamp_ns_to_tick(x[0], self.rate_hz) for x in r], self.pairs(m.TOPIC_INS_RATE),
            [m.stamp_ns_to_tick(x[0], self.rate_hz) for x in a], self.pairs(m.TOPIC_INS_ANGLE),
            n, marker_z=mk[:, 2])

    def run_counters(self) -> dict:
        """The run's counters from the nodes' last /diagnostics, named as in SimResult."""
        out: dict = {}
        plant = self.health.get("plant", {})
        for key in ("command_clamps", "servo_clamps"):
            if key in plant:
                out[key] = int(plant[key])
        for node in ("controller", "estimator"):
            h = self.health.get(node, {})
            if h:
                out[f"{node}_rejected"] = {r: int(h[f"rejected_{r}"]) for r in GUARD_REASONS
                                           if int(h.get(f"rejected_{r}", 0))}
        if "degraded_ticks" in self.health.get("controller", {}):
            out["controller_degraded_ticks"] = int(self.health["controller"]["degraded_ticks"])
        return out

    def result(self, scenario: Scenario, mode: str) -> SimResult:
        """The capture of a complete lockstep run as a :class:`SimResult`."""
        truth = self.sequence(m.TOPIC_TRUTH, m.TRUTH_OFFSET + 2 * m.NF_TRUTH)
        n = truth.shape[0]
        a = truth[:, m.TRUTH_OFFSET:].reshape(n, 2, m.NF_TRUTH)
        rate, angle = self.ins_per_tick(n)
        cmd = self.per_tick(m.TOPIC_COMMAND, n)
        sigma, g_dot = a[:, :, 12:15], a[:, :, 6:9]
        res = SimResult(
            mode=mode, rate_hz=self.rate_hz, t=truth[:, 0], flight_time=truth[:, 2],
            rigid=a[:, :, 0:3], g=a[:, :, 3:6], g_dot=g_dot, delta=a[:, :, 15],
            command=cmd, theta_cmd=np.array([scenario.attitude_command(t)
                                             for t in truth[:, 0]]).reshape(-1, 2),
            ins_rate=rate, ins_angle=angle,
            q_b=np.array([bending_rate(_Sg(sigma[k], g_dot[k])) for k in range(n)]).reshape(-1, 2),
            truth_omega=a[:, :, 9:12], stable=True,
        )
        res.counters.update(self.run_counters())
        est = self.estimates(n) if self.data.get(m.TOPIC_ESTIMATE) else None
        if est is not None:
            est = est[:, m.ESTIMATE_OFFSET:].reshape(-1, 2, m.NF_ESTIMATE)
            m.fill_estimate_series(res, est)
        if mode == "proposed" and self.data.get(m.TOPIC_FREQUENCY_IN_USE):
            used = self.sequence(m.TOPIC_FREQUENCY_IN_USE, m.FREQUENCY_IN_USE_SIZE)[:n]
            if used.shape[0] == n:
                res.omega_used = m.frequency_in_use_from(used)
        return res


class _Sg:
    """The two fields :func:`flv_ros.core.ins.bending_rate` reads."""

    def __init__(self, sigma: np.ndarray, g_dot: np.ndarray):
        self.sigma, self.g_dot = sigma, g_dot


def spin_in_thread(node: Node) -> tuple[threading.Thread, threading.Event, Any]:
    """Spin ``node`` on its own executor in a daemon thread; returns (thread, stop, executor)."""
    from flv_ros.ros.runner import make_executor

    executor = make_executor("events")
    executor.add_node(node)
    stop = threading.Event()

    def loop() -> None:
        while not stop.is_set() and rclpy.ok():
            try:
                executor.spin_once(timeout_sec=0.05)
            except Exception:  # context shut down underneath
                break

    th = threading.Thread(target=loop, name=f"spin-{node.get_name()}", daemon=True)
    th.start()
    return th, stop, executor


__all__ = ["CAPTURED", "Capture", "ParamSpec", "spin_in_thread"]
