"""Shared machinery of the flv_ros nodes: parameters, QoS, tick alignment, health, main loop.

Nothing here computes anything about the vehicle: the nodes are thin adapters over
:mod:`flv_ros.core`, and this module is the adapter plumbing they share.

* :class:`ParamSpec` / :func:`declare_parameters`: parameters declared with descriptors
  (description, range or choices, read-only), validated with a message that names the
  parameter and the allowed range; a bad value raises :class:`InputError` before the
  node creates a single publisher (the node never starts half-configured).
* :func:`loop_qos`: the QoS of the 500 Hz loop topics (reliable, volatile, keep-last with
  a deep queue so that a stall shorter than ``qos_depth`` ticks loses nothing).
* :class:`TickSync`: joins the messages of several topics that describe the same tick
  (FIFO per topic, aligned on the stamps, so a lost message costs one tick, not the run).
* :class:`FlvNode`: the base node: common parameters, core objects loaded from the
  vehicle and scenario files, health on ``/diagnostics`` (also the readiness handshake
  the plant waits for before tick 0).
* :func:`run_node`: ``main()`` of every node: init, spin in a timeout loop, SIGINT/SIGTERM,
  always destroy the node and shut down.
"""

from __future__ import annotations

import contextlib
import math
import signal
import sys
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from flv_ros.core.errors import InputError
from flv_ros.core.scenario import Scenario, load_scenario
from flv_ros.core.vehicle import Vehicle, load_vehicle
from flv_ros.ros.messages import TOPIC_DIAGNOSTICS

TIMING_MODES = ("real-time", "lockstep")
EXECUTORS = ("events", "single")
HEALTH_PERIOD_S = 1.0
READY_MARK = "flv_ros: graph up"  # logged by the plant when tick 0 goes out
DONE_MARK = "flv_ros: run complete"


# ------------------------------------------------------------------ parameters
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


# ------------------------------------------------------------------ QoS
def loop_qos(depth: int) -> QoSProfile:
    """QoS of the fixed-rate sample topics: reliable, volatile, keep-last ``depth``."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=int(depth),
        reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
    )


def clock_qos() -> QoSProfile:
    """QoS of ``/clock`` (reliable keep-last 10; rclpy's time source reads best effort)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def diagnostics_qos() -> QoSProfile:
    """QoS of ``/diagnostics`` (reliable keep-last 100, volatile)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


# ------------------------------------------------------------------ tick alignment
class TickSync:
    """Join one message per topic for each tick, in arrival order, aligned on stamps.

    Messages of each input wait in a FIFO; when every FIFO holds one, the heads are
    emitted together if their stamps agree, otherwise the older heads are dropped
    (counted in :attr:`dropped`): a lost message costs one tick, never the alignment.
    Equal stamps in sequence (an INS with latency repeats its first sample) stay paired
    by their order.

    Parameters
    ----------
    keys : sequence of callable
        One per input: the tick (int) a message describes.
    callback : callable
        Called with the list of the tick's messages, in input order.
    max_queue : int
        A FIFO longer than this loses its oldest message (counted in ``dropped``).
    """

    def __init__(
        self, keys: Sequence[Callable[[Any], int]], callback: Callable[[list], None], *,
        max_queue: int = 10000,
    ):
        self._keys = list(keys)
        self._queues = [deque() for _ in self._keys]
        self._callback = callback
        self._max = max_queue
        self.dropped = 0
        self.emitted = 0

    def put(self, index: int, msg: Any) -> None:
        q = self._queues[index]
        q.append(msg)
        if len(q) > self._max:
            q.popleft()
            self.dropped += 1
        queues = self._queues
        while all(queues):
            stamps = [key(qq[0]) for key, qq in zip(self._keys, queues, strict=True)]
            newest = max(stamps)
            if min(stamps) == newest:
                items = [qq.popleft() for qq in queues]
                self.emitted += 1
                self._callback(items)
            else:
                for qq, s in zip(queues, stamps, strict=False):
                    if s < newest:
                        qq.popleft()
                        self.dropped += 1

    def subscriber(self, index: int) -> Callable[[Any], None]:
        """A subscription callback feeding input ``index``."""
        return lambda msg: self.put(index, msg)


# ------------------------------------------------------------------ the base node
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
        self.finished = False
        self.exit_code = 0
        self._inputs: list = []
        self._outputs: list = []
        self.counters: dict[str, Any] = {}
        self._health_pub = None
        self._was_ready = False
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)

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

    def _health_tick(self) -> None:
        now = self._steady.now().nanoseconds * 1e-9
        ready = self.ready()
        if ready != self._was_ready or now - self._last_health >= HEALTH_PERIOD_S:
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
            "rate_hz": self.params.get("rate_hz"),
        }
        values.update(self.health_values())
        status = DiagnosticStatus(
            level=DiagnosticStatus.OK, name=f"flv_ros: {self.get_name()}",
            message="running" if ready else "waiting for peers", hardware_id="flv_ros",
            values=[KeyValue(key=str(k), value=_kv(v)) for k, v in values.items()],
        )
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self.get_clock().now().to_msg()
        self._health_pub.publish(arr)


def _kv(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def diagnostic_values(status: DiagnosticStatus) -> dict[str, str]:
    """Key/values of one DiagnosticStatus as a dict."""
    return {kv.key: kv.value for kv in status.values}


# ------------------------------------------------------------------ main loop
def make_executor(kind: str):
    """EventsExecutor (``events``, when this rclpy has it) or SingleThreadedExecutor."""
    if kind == "events":
        try:
            from rclpy.experimental.events_executor import EventsExecutor

            return EventsExecutor()
        except ImportError:  # older rclpy (e.g. an early Jazzy) has no EventsExecutor
            pass
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor()


def run_node(node_class: Callable[[], FlvNode], args: Sequence[str] | None = None) -> int:
    """Init rclpy, build and configure the node, spin until done or a signal; clean up.

    ``node_class()`` builds the bare node, ``node.configure()`` declares and validates
    its parameters and creates its endpoints (raising :class:`InputError` on a bad
    value, in which case nothing is published).

    Returns the process exit status: 0 normal, 2 bad parameter/input, 1 any other
    failure, 130/143 after SIGINT/SIGTERM.
    """
    from rclpy.signals import SignalHandlerOptions

    argv = list(sys.argv if args is None else args)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = {"signal": 0}

    def on_signal(signum: int, _frame: Any) -> None:
        stop["signal"] = signum

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    node: FlvNode | None = None
    executor = None
    rc = 0
    try:
        node = node_class()
        node.configure()
        executor = make_executor(node.params.get("executor", "events"))
        executor.add_node(node)
        while not stop["signal"] and not node.finished and rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
        rc = node.exit_code if node.finished else (128 + stop["signal"] if stop["signal"] else 0)
    except InputError as exc:
        name = node.get_name() if node is not None else "node"
        print(f"[{name}] error: {exc}", file=sys.stderr, flush=True)
        rc = 2
    except Exception:  # report, clean up, exit non-zero
        traceback.print_exc()
        rc = 1
    finally:
        if executor is not None and node is not None:
            with contextlib.suppress(Exception):
                executor.remove_node(node)
        if node is not None:
            node.destroy_node()
        if executor is not None:
            with contextlib.suppress(Exception):
                executor.shutdown(timeout_sec=1.0)
        rclpy.try_shutdown()
        for s, h in old.items():
            signal.signal(s, h)
    return rc
