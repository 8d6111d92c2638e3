"""The base node of flv_ros: common parameters, core inputs, health and readiness.

Nothing here computes anything about the vehicle: the nodes are thin adapters over
:mod:`flv_ros.core`.  :class:`FlvNode` declares the common parameters
(:data:`flv_ros.ros.params.COMMON_PARAMS`), loads the vehicle and scenario files,
and publishes its health on ``/diagnostics`` every ``HEALTH_PERIOD_S`` and whenever its
readiness changes; readiness (every tracked input has a publisher, every tracked output
a reader) is the handshake the plant waits for before tick 0.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile

from flv_ros.core.scenario import Scenario, load_scenario
from flv_ros.core.vehicle import Vehicle, load_vehicle
from flv_ros.ros.health import HEALTH_PERIOD_S, health_status
from flv_ros.ros.params import COMMON_PARAMS, ParamSpec, declare_parameters
from flv_ros.ros.qos import diagnostics_qos, loop_qos
from flv_ros.wire.topics import TOPIC_DIAGNOSTICS

READY_MARK = "flv_ros: graph up"  # logged by the plant when tick 0 goes out
DONE_MARK = "flv_ros: run complete"


class FlvNode(Node):
    """Base of the flv_ros nodes (see the module docstring).

    Subclasses implement :meth:`configure`: call :meth:`setup` with their own parameter
    specs, create their
    publishers/subscriptions, then register the loop endpoints whose matching makes the
    node ready (:meth:`track_inputs`, :meth:`track_outputs`).
    """

    def __init__(self, name: str, **kwargs: Any):
        super().__init__(name, **kwargs)
        self.params: dict[str, Any] = {}
        from rclpy.task import Future

        self.done_future = Future()  # completed when ``finished`` is set: ends the spin
        self.finished = False
        self.exit_code = 0
        self._inputs: list = []
        self._outputs: list = []
        self.counters: dict[str, Any] = {}
        self._health_pub = None
        self._was_ready = False
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        # identifies this process's incarnation (the plant waits for a new one on restart)
        self.instance = f"{os.getpid()}-{self._steady.now().nanoseconds}"

    @property
    def finished(self) -> bool:
        """The node is done: :func:`run_node` stops spinning and exits."""
        return self._finished

    @finished.setter
    def finished(self, value: bool) -> None:
        self._finished = bool(value)
        if self._finished and not self.done_future.done():
            self.done_future.set_result(True)

    def configure(self) -> None:
        """Declare parameters, load the core objects, create endpoints (subclasses)."""
        raise NotImplementedError

    def setup(self, specs: Sequence[ParamSpec] = ()) -> None:
        """Declare and validate the common and the node's parameters (raises InputError)."""
        self.params = declare_parameters(self, tuple(COMMON_PARAMS) + tuple(specs))

    @property
    def rate_hz(self) -> float:
        return float(self.params["rate_hz"])

    @property
    def lockstep(self) -> bool:
        return self.params["timing"] == "lockstep"

    def load_core_inputs(self) -> tuple[Vehicle, Scenario]:
        """Vehicle and scenario from the file parameters, the scenario at ``rate_hz``."""
        vehicle = load_vehicle(self.params["vehicle_file"] or None)
        scenario = load_scenario(self.params["scenario_file"] or None, vehicle=vehicle)
        if scenario.rate_hz != self.rate_hz:
            scenario = scenario.with_overrides(rate_hz=self.rate_hz)
        return vehicle, scenario

    def qos(self) -> QoSProfile:
        return loop_qos(self.params["qos_depth"])

    # ------------------------------------------------------------ health / readiness
    def start_health(self) -> None:
        """Publish health on /diagnostics every second (steady clock) and on readiness."""
        self._health_pub = self.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS,
                                                 diagnostics_qos())
        self.create_timer(0.1, self._health_tick, clock=self._steady)
        self._last_health = -1e18

    def track_inputs(self, subs: Sequence) -> None:
        self._inputs.extend(subs)

    def track_outputs(self, pubs: Sequence) -> None:
        self._outputs.extend(pubs)

    def inputs_matched(self) -> bool:
        return all(s.get_publisher_count() >= 1 for s in self._inputs)

    def outputs_matched(self) -> bool:
        return all(p.get_subscription_count() >= 1 for p in self._outputs)

    def ready(self) -> bool:
        return self.inputs_matched() and self.outputs_matched()

    def health_values(self) -> dict[str, Any]:
        """Key/values published on /diagnostics (subclasses extend)."""
        return dict(self.counters)

    def health_level(self) -> tuple[int, str]:
        """(DiagnosticStatus level, message) of the node's health (subclasses refine)."""
        return DiagnosticStatus.OK, "running"

    def matched(self) -> dict[str, int]:
        """Readers matched by each of the node's loop publishers (``matched:<topic>``)."""
        return {f"matched:{p.topic_name}": p.get_subscription_count() for p in self._outputs}

    def _health_tick(self) -> None:
        now = self._steady.now().nanoseconds * 1e-9
        ready = self.ready()
        sig = (ready, tuple(self.matched().values()))
        if sig != getattr(self, "_sig", None) or now - self._last_health >= HEALTH_PERIOD_S:
            self._sig = sig
            self._was_ready = ready
            self._last_health = now
            self.publish_health(ready)

    def publish_health(self, ready: bool | None = None) -> None:
        if self._health_pub is None:
            return
        ready = self.ready() if ready is None else ready
        values = {
            "ready": ready, "inputs_matched": self.inputs_matched(),
            "outputs_matched": self.outputs_matched(), "timing": self.params.get("timing"),
            "rate_hz": self.params.get("rate_hz"), "instance": self.instance,
        }
        values.update(self.matched())
        values.update(self.health_values())
        level, text = self.health_level()
        status = health_status(self.get_name(), level,
                               text if ready else "waiting for peers", values)
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self.get_clock().now().to_msg()
        self._health_pub.publish(arr)

    def publish_final_health(self) -> None:
        """Last health message at shutdown, waited for until every reader acknowledged it."""
        if self._health_pub is None:
            return
        self.publish_health()
        from rclpy.duration import Duration

        with contextlib.suppress(Exception):
            self._health_pub.wait_for_all_acked(Duration(seconds=1.0))
