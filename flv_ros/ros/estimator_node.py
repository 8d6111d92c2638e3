"""``estimator`` node: the sub-band frequency estimator (DESIGN §3) on the graph.

One :class:`flv_ros.core.estimator.SubbandEstimator` per plane, built exactly as the
offline loop builds them (:func:`flv_ros.core.closed_loop.make_estimators`).  Each
``/flv/ins/rate`` sample is fed to both (pitch = y, yaw = z); both planes' outputs
(omega_hat, amplitude, band SNR, lock, rejected count) go out in one
``/flv/estimator/modes`` message carrying the INS sample's time and tick.  Event driven
in both timing modes: one output per INS sample.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from geometry_msgs.msg import Vector3Stamped
from std_msgs.msg import Float64MultiArray

from flv_ros.core.closed_loop import make_estimators
from flv_ros.ros import messages as m
from flv_ros.ros.common import FlvNode, run_node


class EstimatorNode(FlvNode):
    """The estimator adapter (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("estimator")

    def configure(self) -> None:
        self.setup()
        vehicle, _scenario = self.load_core_inputs()
        self.estimators = make_estimators(vehicle, self.rate_hz)
        qos = self.qos()
        self.pub = self.create_publisher(Float64MultiArray, m.TOPIC_ESTIMATE, qos)
        self.sub = self.create_subscription(Vector3Stamped, m.TOPIC_INS_RATE, self._on_rate, qos)
        self.track_inputs([self.sub])
        self.counters = {"samples": 0}
        self.start_health()
        self.get_logger().info(f"estimator up: {self.params['timing']}, {self.rate_hz:g} Hz")

    def _on_rate(self, msg: Vector3Stamped) -> None:
        k = m.stamp_ns_to_tick(m.stamp_ns(msg), self.rate_hz)
        q = (msg.vector.y, msg.vector.z)
        outs = [self.estimators[i].update(q[i]) for i in (0, 1)]
        self.pub.publish(m.estimate_message(m.tick_time(k, self.rate_hz), k, outs))
        self.counters["samples"] += 1

    def health_values(self) -> dict:
        v = dict(self.counters)
        for i, p in enumerate(m.PLANES):
            v[f"rejected_{p}"] = self.estimators[i].rejected
        return v


def main(args: Sequence[str] | None = None) -> int:
    """Console entry point: ``estimator [--ros-args ...]``."""
    return run_node(EstimatorNode, args)


if __name__ == "__main__":
    sys.exit(main())
