"""``ins`` node: the INS model (:class:`flv_ros.core.ins.Ins`, Eq. 3) on the graph.

Subscribes to ``/flv/plant/truth``, measures each tick's truth with the core and
publishes ``/flv/ins/rate`` (y = q_T, z = r_T, rad/s) and ``/flv/ins/angle``
(y = theta_T, z = psi_T, rad), stamped with the time of the sample (with a sensor
latency of L ticks, the sample of tick k - L).  Event driven in both timing modes: one
sample per truth tick.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from geometry_msgs.msg import Vector3Stamped
from std_msgs.msg import Float64MultiArray

from flv_ros.core.ins import Ins
from flv_ros.ros import messages as m
from flv_ros.ros.common import FlvNode, run_node


class InsNode(FlvNode):
    """The INS adapter (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("ins")

    def configure(self) -> None:
        self.setup()
        _vehicle, scenario = self.load_core_inputs()
        self.ins = Ins(scenario.sensor, seed=scenario.seed)
        qos = self.qos()
        self.rate_pub = self.create_publisher(Vector3Stamped, m.TOPIC_INS_RATE, qos)
        self.angle_pub = self.create_publisher(Vector3Stamped, m.TOPIC_INS_ANGLE, qos)
        self.sub = self.create_subscription(Float64MultiArray, m.TOPIC_TRUTH, self._on_truth, qos)
        self.track_inputs([self.sub])
        self.track_outputs([self.rate_pub, self.angle_pub])
        self.counters = {"samples": 0, "rejected": 0}
        self.start_health()
        self.get_logger().info(f"ins up: {self.params['timing']}, {self.rate_hz:g} Hz")

    def _on_truth(self, msg: Float64MultiArray) -> None:
        try:
            truth = m.truth_from_message(msg)
        except ValueError:
            self.counters["rejected"] += 1
            return
        sample = self.ins.measure(truth)
        if sample is None:  # a sensor dropout (scenario fault): nothing goes out this tick
            self.counters["dropouts"] = self.counters.get("dropouts", 0) + 1
            return
        rate, angle = m.ins_messages(sample, self.rate_hz)
        self.rate_pub.publish(rate)
        self.angle_pub.publish(angle)
        self.counters["samples"] += 1


def main(args: Sequence[str] | None = None) -> int:
    """Console entry point: ``ins [--ros-args ...]``."""
    return run_node(InsNode, args)


if __name__ == "__main__":
    sys.exit(main())
