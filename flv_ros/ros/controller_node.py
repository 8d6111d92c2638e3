"""``controller`` node: autopilot + vibration control (:class:`flv_ros.core.controller.Controller`).

One command per tick k, computed exactly as :func:`flv_ros.core.closed_loop.simulate`
does: ``controller.command(sample_or_None, estimates, k=k)``, published on
``/flv/controller/command`` (y = pitch, z = yaw, rad; x = 0) stamped t_k, then the
marker ``/flv/controller/tick`` ``[k, the command's digest]``, which the plant checks
(:class:`flv_ros.wire.pair_join.PairJoin`), and after it, in ``proposed`` mode, the frequency each
vibration component acts at on ``/flv/controller/frequency_in_use`` (0 = off), so a bag
scores ``used_freq_error_rel`` as the offline loop does (the publisher exists in every
mode, silent in the others: about 2 % of a core at 500 Hz).  The core guards the
input (non-finite, stale, future, missing samples are rejected and the last accepted one
held); after ``STALE_TIMEOUT_S`` (20 ms) without an accepted sample the command is the
rigid autopilot alone with the vibration components faded out over 0.2 s, and they fade
back in when samples return.

Clocking (see :class:`flv_ros.wire.tick_inputs.TickInputs`): tick k is produced when the INS
marker ``/flv/ins/tick`` of tick k is held together with the ``/flv/ins/rate`` and
``/flv/ins/angle`` messages it announces (none in a dropout) and, when the
vibration-control mode needs the estimator, in lockstep the ``/flv/estimator/modes``
message of tick k: the first one whose digest the estimator's marker
``/flv/estimator/tick`` of tick k carries (an estimate without one is foreign,
``foreign_unverified``).  In real time the
controller never waits for the estimator (it uses the newest estimate it holds, normally
that of tick k - 1) and it keeps its own tick: it follows the plant's ``/clock``
(published every tick in both modes): when no INS marker has arrived for
``WATCHDOG_GRACE_S`` (20 ms, steady clock) while the plant is at tick c, every tick up
to c - ``WATCHDOG_GRACE_TICKS`` not yet produced is produced with no sample (counted in
``watchdog_ticks``).  A dead or silent INS thus drives the controller into its fallback
within about 40 ms (grace + 10 missing ticks) of its last sample, and the plant keeps
receiving commands; a merely late but flowing INS (CPU load) does not trigger it.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray, Int64MultiArray

from flv_ros import wire as m
from flv_ros.core.controller import VIBRATION_MODES, Controller, acts_at_frequencies
from flv_ros.core.input_guard import REASONS
from flv_ros.core.ins import InsSample
from flv_ros.ros.health import Overruns
from flv_ros.ros.node_base import FlvNode
from flv_ros.ros.params import ParamSpec
from flv_ros.ros.qos import clock_qos
from flv_ros.ros.runner import run_node
from flv_ros.wire.tick_inputs import TickInputs

WATCHDOG_GRACE_TICKS = 5  # real time: a marker this many ticks overdue = a missing tick
WATCHDOG_GRACE_S = 0.02  # ... once no marker at all arrived for this long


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
        self.marker_pub = self.create_publisher(Int64MultiArray, m.TOPIC_COMMAND_TICK, qos)
        # the frequency each vibration component acts at (the L1 check's eps), published
        # in the modes that have such components; the publisher exists in every mode, so
        # a recorder waiting for the contract's topics matches it
        self.freq_pub = self.create_publisher(Float64MultiArray, m.TOPIC_FREQUENCY_IN_USE,
                                              qos)
        self.publishes_frequencies = acts_at_frequencies(self.params["vibration_control"])
        policy = "none"
        if self.needs_estimator:
            policy = "join" if self.lockstep else "latest"
        now = None if self.lockstep else self._now
        self.inputs = TickInputs(self.rate_hz, self._on_tick, angle=True, estimate=policy,
                                 now=now)
        subs = [
            self.create_subscription(Vector3Stamped, m.TOPIC_INS_RATE, self.inputs.on_rate, qos,
                                     raw=True),
            self.create_subscription(Vector3Stamped, m.TOPIC_INS_ANGLE, self.inputs.on_angle,
                                     qos, raw=True),
            self.create_subscription(Int64MultiArray, m.TOPIC_INS_TICK, self.inputs.on_marker,
                                     qos, raw=True),
        ]
        if self.needs_estimator:
            subs.append(self.create_subscription(Float64MultiArray, m.TOPIC_ESTIMATE,
                                                 self.inputs.on_estimate, qos, raw=True))
            subs.append(self.create_subscription(Int64MultiArray, m.TOPIC_ESTIMATE_TICK,
                                                 self.inputs.on_estimate_marker, qos,
                                                 raw=True))
        self.track_inputs(subs)
        self.track_outputs([self.pub])  # the marker's reader is the command's (the plant)
        self.overruns = Overruns(self.rate_hz)
        self.counters = {"commands": 0, "watchdog_ticks": 0}
        if not self.lockstep:
            self.create_subscription(Clock, m.TOPIC_CLOCK, self._watchdog, clock_qos())
        self.start_health()
        self.get_logger().info(
            f"controller up: {self.params['timing']}, {self.rate_hz:g} Hz, vibration control "
            f"{self.params['vibration_control']}")

    def _now(self) -> float:
        return self._steady.now().nanoseconds * 1e-9

    def _on_tick(self, k: int, rate: m.Stamped3 | None, angle: m.Stamped3 | None,
                 est: np.ndarray | None) -> None:
        self.overruns.start()
        sample = None
        if rate is not None:
            s = m.stamp_ns_to_tick(rate.ns, self.rate_hz)
            sample = InsSample(k=s, t=m.tick_time(s, self.rate_hz),
                               rate=np.array((rate.y, rate.z)), angle=np.array((angle.y, angle.z)),
                               values=(rate.y, rate.z, angle.y, angle.z))
        estimates = m.estimator_outputs_from(est) if est is not None else None
        u = self.controller.command(sample, estimates, k=k)
        u = (float(u[0]), float(u[1]))
        self.pub.publish(m.v3_cdr(m.tick_to_stamp_ns(k, self.rate_hz), 0.0, *u))
        self.marker_pub.publish(m.command_marker_cdr(k, m.command_digest(k, u)))
        # built only when a reader is matched (rclcpp's idiom: 1 us to ask, 10 to build;
        # unread, DDS would drop it anyway)
        if self.publishes_frequencies and self.freq_pub.get_subscription_count():
            vib = self.controller.vibration
            self.freq_pub.publish(m.frequency_in_use_cdr(
                k, m.tick_time(k, self.rate_hz), (vib.frequency_in_use(0),
                                                  vib.frequency_in_use(1))))
        self.counters["commands"] += 1
        self.overruns.stop()

    def _watchdog(self, msg: Clock) -> None:
        """Real time: produce the ticks whose INS marker is overdue, with no sample."""
        if self.inputs.last_tick < 0 or self._now() - self.inputs.t_marker < WATCHDOG_GRACE_S:
            return
        c = msg.clock
        due = m.stamp_ns_to_tick(c.sec * 1_000_000_000 + c.nanosec, self.rate_hz) \
            - WATCHDOG_GRACE_TICKS
        while self.inputs.last_tick < due:
            self.counters["watchdog_ticks"] += 1
            self.inputs.emit_missing(self.inputs.last_tick + 1)

    def health_level(self) -> tuple[int, str]:
        if self.controller.degraded:
            return DiagnosticStatus.WARN, "degraded: stale input, rigid autopilot only"
        return DiagnosticStatus.OK, "running"

    def health_values(self) -> dict:
        c = self.controller
        v = dict(self.counters)
        for r in ("missing", *REASONS):
            v[f"rejected_{r}"] = int(c.guard.rejected.get(r, 0))
        v.update(self.inputs.health_values())
        v["degraded"] = c.degraded
        v["degraded_ticks"] = c.stale_ticks
        v["fade"] = round(c.fade, 6)
        v.update(self.overruns.values())
        v["last_tick"] = self.inputs.last_tick
        v["vibration_control"] = self.params["vibration_control"]
        v["needs_estimator"] = self.needs_estimator
        return v


def main(args: Sequence[str] | None = None) -> int:
    """Console entry point: ``controller [--ros-args ...]``."""
    return run_node(ControllerNode, args)


if __name__ == "__main__":
    sys.exit(main())
