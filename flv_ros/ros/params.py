"""Node parameters declared with descriptors: description, range or choices, read-only.

A :class:`ParamSpec` declares one parameter with a ``ParameterDescriptor`` (so
``ros2 param describe /controller vibration_control`` shows the description and the
allowed values or range) and validates its value with a message naming the parameter
and the allowed range; a bad value raises :class:`InputError` before the node creates a
single publisher (the node never starts half-configured).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node

from flv_ros.core.errors import InputError

TIMING_MODES = ("real-time", "lockstep")
EXECUTORS = ("events", "single")


@dataclass(frozen=True)
class ParamSpec:
    """One node parameter: name, default (its type is the parameter's type), limits."""

    name: str
    default: Any
    description: str
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = True

    def allowed(self) -> str:
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.minimum is not None or self.maximum is not None:
            lo = "-inf" if self.minimum is None else f"{self.minimum:g}"
            hi = "inf" if self.maximum is None else f"{self.maximum:g}"
            return f"[{lo}, {hi}]"
        return f"a {type(self.default).__name__}"

    def descriptor(self) -> ParameterDescriptor:
        d = ParameterDescriptor(
            description=f"{self.description} (allowed: {self.allowed()})",
            read_only=self.read_only,
            dynamic_typing=isinstance(self.default, float),  # accept 500 for 500.0
        )
        if self.choices is not None:
            d.additional_constraints = "one of: " + ", ".join(self.choices)
        bounded = self.minimum is not None or self.maximum is not None
        if isinstance(self.default, float) and bounded:
            d.floating_point_range = [FloatingPointRange(
                from_value=float(-sys.float_info.max if self.minimum is None else self.minimum),
                to_value=float(sys.float_info.max if self.maximum is None else self.maximum),
                step=0.0,
            )]
        elif isinstance(self.default, int) and not isinstance(self.default, bool) and (
            self.minimum is not None or self.maximum is not None
        ):
            d.integer_range = [IntegerRange(
                from_value=int(-(2**62) if self.minimum is None else self.minimum),
                to_value=int(2**62 if self.maximum is None else self.maximum),
                step=1,
            )]
        return d

    def check(self, value: Any, node_name: str) -> Any:
        """The validated value (ints accepted for floats); :class:`InputError` otherwise."""

        def bad(why: str) -> InputError:
            return InputError(
                f"parameter {self.name!r} = {value!r} {why}; allowed: {self.allowed()}",
                source=f"node {node_name}",
            )

        want = type(self.default)
        if want is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise bad(f"has type {type(value).__name__}, expected a number")
            value = float(value)
            if not math.isfinite(value):
                raise bad("is not finite")
        elif want is bool:
            if not isinstance(value, bool):
                raise bad(f"has type {type(value).__name__}, expected a bool")
        elif want is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise bad(f"has type {type(value).__name__}, expected an integer")
        elif want is str and not isinstance(value, str):
            raise bad(f"has type {type(value).__name__}, expected a string")
        if self.choices is not None and value not in self.choices:
            raise bad("is not allowed")
        if self.minimum is not None and value < self.minimum:
            raise bad("is below the range")
        if self.maximum is not None and value > self.maximum:
            raise bad("is above the range")
        return value


COMMON_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("rate_hz", 500.0, "graph rate: every node publishes at this rate, Hz",
              minimum=10.0, maximum=5000.0),
    ParamSpec("timing", "real-time", "timing mode: real-time (the plant ticks on a wall-clock "
              "timer) or lockstep (the plant advances only once it holds the command)",
              choices=TIMING_MODES),
    ParamSpec("vehicle_file", "", "vehicle YAML file; empty: the packaged default"),
    ParamSpec("scenario_file", "", "scenario YAML file; empty: the packaged default"),
    ParamSpec("qos_depth", 1000, "queue depth of the loop topics (reliable, keep-last), "
              "messages", minimum=10, maximum=100000),
    ParamSpec("executor", "events", "rclpy executor: events (EventsExecutor, cheaper) or "
              "single (SingleThreadedExecutor)", choices=EXECUTORS),
    ParamSpec("intra_process", True, "composed graph: hand the loop messages between the "
              "process's nodes directly, writing them to DDS only for readers outside it "
              "(false: every message through DDS)"),
    ParamSpec("rt_priority", 0, "real time: SCHED_FIFO priority of the node process's threads "
              "(0: the normal scheduler; lockstep: not used); needs CAP_SYS_NICE or an rtprio "
              "limit", minimum=0, maximum=98),
)


def declare_parameters(node: Node, specs: Sequence[ParamSpec]) -> dict[str, Any]:
    """Declare ``specs`` on ``node`` and return their validated values.

    Raises
    ------
    InputError
        A value of the wrong type or outside its range, naming the parameter and range.
    """
    values: dict[str, Any] = {}
    name = node.get_name()
    for spec in specs:
        try:
            p = node.declare_parameter(spec.name, spec.default, spec.descriptor())
        except Exception as exc:  # rclpy's type/range exceptions, refused with our message
            raise InputError(
                f"parameter {spec.name!r} refused ({exc.__class__.__name__}: "
                f"{str(exc).strip()}); allowed: {spec.allowed()}",
                source=f"node {name}",
            ) from None
        values[spec.name] = spec.check(p.value, name)
    return values
