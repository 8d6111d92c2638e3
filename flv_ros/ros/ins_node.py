"""``ins`` node: the INS model (:class:`flv_ros.core.ins.Ins`, Eq. 3) on the graph.

Subscribes to ``/flv/plant/truth``, measures each tick's truth with the core (the
scenario's INS faults included: dropout, non-finite burst, stuck sensor, noise burst)
and publishes ``/flv/ins/rate`` (y = q_T, z = r_T, rad/s) and ``/flv/ins/angle``
(y = theta_T, z = psi_T, rad), stamped with the time of the sample (with a sensor
latency of L ticks, the sample of tick k - L; a stuck sensor repeats the previous
sample, stamp included), then the tick marker ``/flv/ins/tick`` (``Int64MultiArray``
``[k, sample_k, digest]``: which sample went out for tick k, -1 for none, and the
digest that binds the marker to those two messages, :mod:`flv_ros.wire.markers`).  In a
dropout only the marker goes out: the estimator and the controller still produce tick k
(see :class:`flv_ros.wire.tick_inputs.TickInputs`).  Event driven in both timing modes: one
marker per truth tick.

Truth messages that cannot be the plant's next tick are rejected and counted by reason
(``rejected_shape``, ``rejected_nonfinite``, ``rejected_stale``, ``rejected_future``)
and never reach the core (its noise sequence stays the offline one).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

import numpy as np
from geometry_msgs.msg import Vector3Stamped
from std_msgs.msg import Float64MultiArray, Int64MultiArray

from flv_ros import wire as m
from flv_ros.core.ins import Ins
from flv_ros.ros.health import Overruns
from flv_ros.ros.node_base import FlvNode
from flv_ros.ros.runner import run_node
from flv_ros.wire.tick_inputs import FUTURE_TICKS

TRUTH_SIZE = m.TRUTH_OFFSET + 2 * m.NF_TRUTH


class InsNode(FlvNode):
    """The INS adapter (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("ins")

    def configure(self) -> None:
        self.setup()
        _vehicle, scenario = self.load_core_inputs()
        self.ins = Ins(scenario.sensor, seed=scenario.seed, faults=scenario.faults)
        qos = self.qos()
        self.rate_pub = self.create_publisher(Vector3Stamped, m.TOPIC_INS_RATE, qos)
        self.angle_pub = self.create_publisher(Vector3Stamped, m.TOPIC_INS_ANGLE, qos)
        self.tick_pub = self.create_publisher(Int64MultiArray, m.TOPIC_INS_TICK, qos)
        self.sub = self.create_subscription(Float64MultiArray, m.TOPIC_TRUTH, self._on_truth, qos,
                                            raw=True)
        self.track_inputs([self.sub])
        self.track_outputs([self.rate_pub, self.angle_pub, self.tick_pub])
        self.last_k = -1
        self.overruns = Overruns(self.rate_hz)
        self.counters = {"ticks": 0, "samples": 0, "dropouts": 0, "rejected_shape": 0,
                         "rejected_nonfinite": 0, "rejected_stale": 0, "rejected_future": 0,
                         "overruns": 0}
        self.start_health()
        self.get_logger().info(f"ins up: {self.params['timing']}, {self.rate_hz:g} Hz")

    def _check(self, data: np.ndarray | None) -> str:
        if data is None:
            return "shape"
        why = m.array_problem(data, TRUTH_SIZE)
        if why:
            return why
        k = int(data[1])
        if k <= self.last_k:
            return "stale"
        if self.last_k >= 0 and k > self.last_k + 1 + FUTURE_TICKS:
            return "future"
        return ""

    def _on_truth(self, raw: bytes) -> None:
        data = m.TRUTH_CODEC.decode(raw)
        why = self._check(data)
        if why:
            self.counters[f"rejected_{why}"] += 1
            return
        self.overruns.start()
        truth = m.truth_from_message(data)
        k = self.last_k = truth.k
        sample = self.ins.measure(truth)
        if sample is None:  # a sensor dropout (scenario fault): only the marker goes out
            self.counters["dropouts"] += 1
            self.tick_pub.publish(m.ins_marker_cdr(k, None))
        else:
            s = sample.k
            r0, r1, a0, a1 = sample.floats()
            rate, angle = (r0, r1), (a0, a1)
            sample_ns = m.tick_to_stamp_ns(s, self.rate_hz)
            self.rate_pub.publish(m.v3_cdr(sample_ns, 0.0, *rate))
            self.angle_pub.publish(m.v3_cdr(sample_ns, 0.0, *angle))
            self.counters["samples"] += 1
            self.tick_pub.publish(m.ins_marker_cdr(k, s, rate, angle))
        self.counters["ticks"] += 1
        self.overruns.stop()

    def health_values(self) -> dict:
        v = dict(self.counters)
        v.update(self.overruns.values())
        return v


def main(args: Sequence[str] | None = None) -> int:
    """Console entry point: ``ins [--ros-args ...]``."""
    return run_node(InsNode, args)


if __name__ == "__main__":
    sys.exit(main())
