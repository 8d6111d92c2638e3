"""The node registry: every node of the graph, its module, its place in the order, its topics.

One table (:data:`NODES`) from which the rest derives: the console scripts of
``setup.py`` (:func:`console_scripts`), ``flv-ros node`` (:func:`node_names`), the
launcher's start and stop order (:data:`START_ORDER`, :data:`STOP_ORDER`), the launch
file's loop nodes (:data:`LOOP_NODES`), the recorder's default topic list
(:func:`published_topics`) and the contract check (the contract's ``publisher`` of each
topic is the node listing it here).

The loop nodes are listed in data-flow order (plant -> ins -> estimator -> controller ->
plant); the launcher starts consumers first (each is subscribed before its producer
publishes) and stops producers first (each consumer still takes what is in flight).
Standard library only (``setup.py`` imports it before any dependency is installed).
"""

from __future__ import annotations

from dataclasses import dataclass

from flv_ros.wire import topics as t

VECTOR3_STAMPED = "geometry_msgs/msg/Vector3Stamped"
FLOAT64_ARRAY = "std_msgs/msg/Float64MultiArray"
INT64_ARRAY = "std_msgs/msg/Int64MultiArray"


@dataclass(frozen=True)
class NodeSpec:
    """One node: its ROS name, module (``main()`` entry point), whether it is one of the
    closed-loop nodes the launcher starts, and the topics (name -> type) it publishes."""

    name: str
    loop: bool
    publishes: tuple[tuple[str, str], ...]

    @property
    def module(self) -> str:
        return f"flv_ros.ros.{self.name}_node"


_DIAG = (t.TOPIC_DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray")

NODES: tuple[NodeSpec, ...] = (
    NodeSpec("plant", True, (
        (t.TOPIC_CLOCK, "rosgraph_msgs/msg/Clock"), (t.TOPIC_TRUTH, FLOAT64_ARRAY),
        (t.TOPIC_DEFLECTION, VECTOR3_STAMPED), _DIAG)),
    NodeSpec("ins", True, (
        (t.TOPIC_INS_RATE, VECTOR3_STAMPED), (t.TOPIC_INS_ANGLE, VECTOR3_STAMPED),
        (t.TOPIC_INS_TICK, INT64_ARRAY), _DIAG)),
    NodeSpec("estimator", True, (
        (t.TOPIC_ESTIMATE, FLOAT64_ARRAY), (t.TOPIC_ESTIMATE_TICK, INT64_ARRAY), _DIAG)),
    NodeSpec("controller", True, (
        (t.TOPIC_COMMAND, VECTOR3_STAMPED), (t.TOPIC_COMMAND_TICK, INT64_ARRAY),
        (t.TOPIC_FREQUENCY_IN_USE, FLOAT64_ARRAY), _DIAG)),
    NodeSpec("recorder", False, ()),
    NodeSpec("graph", False, ()),  # the four loop nodes composed in one process
)

LOOP_NODES: tuple[str, ...] = tuple(n.name for n in NODES if n.loop)  # data-flow order
START_ORDER: tuple[str, ...] = tuple(reversed(LOOP_NODES))  # consumers first
STOP_ORDER: tuple[str, ...] = LOOP_NODES  # producers first


def node(name: str) -> NodeSpec:
    """The registry entry of ``name`` (KeyError if there is none)."""
    for n in NODES:
        if n.name == name:
            return n
    raise KeyError(name)


def node_names() -> tuple[str, ...]:
    """Every node name, loop nodes first."""
    return tuple(n.name for n in NODES)


def console_scripts(bare: bool) -> list[str]:
    """Entry points: ``flv-ros-<node>`` for every node, and the bare ``<node>`` names
    (``ros2 run flv_ros <node>``) when ``bare``."""
    out = [f"flv-ros-{n.name} = {n.module}:main" for n in NODES]
    if bare:
        out += [f"{n.name} = {n.module}:main" for n in NODES]
    return out


def published_topics() -> dict[str, str]:
    """Every topic (name -> type) some node of the graph publishes, in registry order."""
    out: dict[str, str] = {}
    for n in NODES:
        out.update(dict(n.publishes))
    return out


def publishers(topic: str) -> tuple[str, ...]:
    """The nodes that publish ``topic``."""
    return tuple(n.name for n in NODES if topic in dict(n.publishes))
