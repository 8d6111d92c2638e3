"""``controller`` node: autopilot + vibration control (:class:`flv_ros.core.controller.Controller`).

Joins, per tick, ``/flv/ins/rate`` and ``/flv/ins/angle`` (and, when the selected
vibration-control mode needs the estimator, ``/flv/estimator/modes``),
rebuilds the core's :class:`~flv_ros.core.ins.InsSample` and per-plane
:class:`~flv_ros.core.estimator.EstimatorOutput`, and publishes the deflection command
on ``/flv/controller/command`` (y = pitch, z = yaw, rad) stamped with the INS sample's
stamp.  Event driven in both timing modes: one command per INS sample.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from geometry_msgs.msg import Vector3Stamped
from std_msgs.msg import Float64MultiArray

from flv_ros.core.controller import VIBRATION_MODES, Controller
from flv_ros.ros import messages as m
from flv_ros.ros.common import FlvNode, ParamSpec, TickSync, run_node


def controller_params() -> tuple[ParamSpec, ...]:
    return (
        ParamSpec("vibration_control", "none", "vibration-control mode",
                  choices=tuple(VIBRATION_MODES)),
    )


class ControllerNode(FlvNode):
    """The controller adapter (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("controller")

    def configure(self) -> None:
        self.setup(controller_params())
        vehicle, scenario = self.load_core_inputs()
        self.controller = Controller(vehicle, scenario, mode=self.params["vibration_control"])
        self.needs_estimator = self.controller.needs_estimator
        qos = self.qos()
        self.pub = self.create_publisher(Vector3Stamped, m.TOPIC_COMMAND, qos)
        def stamp_tick(msg: Vector3Stamped) -> int:
            return m.stamp_ns_to_tick(m.stamp_ns(msg), self.rate_hz)

        inputs = [(Vector3Stamped, m.TOPIC_INS_RATE), (Vector3Stamped, m.TOPIC_INS_ANGLE)]
        keys = [stamp_tick, stamp_tick]
        if self.needs_estimator:
            inputs.append((Float64MultiArray, m.TOPIC_ESTIMATE))
            keys.append(m.array_tick)
        self.sync = TickSync(keys, self._on_tick)
        subs = [self.create_subscription(kind, topic, self.sync.subscriber(i), qos)
                for i, (kind, topic) in enumerate(inputs)]
        self.track_inputs(subs)
        self.track_outputs([self.pub])
        self.counters = {"commands": 0, "dropped": 0}
        self.start_health()
        self.get_logger().info(
            f"controller up: {self.params['timing']}, {self.rate_hz:g} Hz, vibration control "
            f"{self.params['vibration_control']}")

    def _on_tick(self, msgs: list) -> None:
        rate, angle = msgs[0], msgs[1]
        sample = m.ins_sample_from(rate, angle, self.rate_hz)
        estimates = None
        if self.needs_estimator:
            estimates = m.estimator_outputs_from(msgs[2])
        u = self.controller.command(sample, estimates)
        self.pub.publish(m.command_message(rate.header.stamp, u))
        self.counters["commands"] += 1

    def health_values(self) -> dict:
        self.counters["dropped"] = self.sync.dropped
        v = dict(self.counters)
        v["vibration_control"] = self.params["vibration_control"]
        v["needs_estimator"] = self.needs_estimator
        return v


def main(args: Sequence[str] | None = None) -> int:
    """Console entry point: ``controller [--ros-args ...]``."""
    return run_node(ControllerNode, args)


if __name__ == "__main__":
    sys.exit(main())
