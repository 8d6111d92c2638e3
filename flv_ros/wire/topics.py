"""Topic names, frame and stamp arithmetic of the graph.

Every sample message is stamped with the simulation time of the sample it describes,
``t_k = k / rate_hz`` (integer nanoseconds, :func:`tick_to_stamp_ns`), in both timing
modes; the plant publishes the same time on ``/clock``.  A receiver recovers the tick
with :func:`stamp_ns_to_tick` (``k = round(ns rate_hz / 1e9)``) and the core's float time
with :func:`tick_time` (``k * (1 / rate_hz)``, exactly as
:class:`flv_ros.core.plant.Plant` computes it).

Axis conventions (REP 103): a per-plane scalar pair travels in a ``Vector3`` as
``y = pitch``, ``z = yaw`` (``x`` = roll, unused, 0).  The physical topics carry
nothing else: the integrity digests travel on the tick-marker topics
(:mod:`flv_ros.wire.markers`).
"""

from __future__ import annotations

LAYOUT_VERSION = 3  # msg_schemas/topics.yaml ``version``; bags of versions 2, 1: wire.legacy
PLANES = ("pitch", "yaw")
FRAME_ID = "flv_body"  # body frame of the vehicle, x forward, y/z pitch/yaw axes

TOPIC_CLOCK = "/clock"
TOPIC_DIAGNOSTICS = "/diagnostics"
TOPIC_TRUTH = "/flv/plant/truth"
TOPIC_DEFLECTION = "/flv/plant/deflection"
TOPIC_INS_RATE = "/flv/ins/rate"
TOPIC_INS_ANGLE = "/flv/ins/angle"
TOPIC_ESTIMATE = "/flv/estimator/modes"
TOPIC_COMMAND = "/flv/controller/command"
TOPIC_INS_TICK = "/flv/ins/tick"
TOPIC_ESTIMATE_TICK = "/flv/estimator/tick"
TOPIC_COMMAND_TICK = "/flv/controller/tick"
TOPIC_FREQUENCY_IN_USE = "/flv/controller/frequency_in_use"


def tick_to_stamp_ns(k: int, rate_hz: float) -> int:
    """Stamp (ns) of tick ``k``: ``round(k 1e9 / rate_hz)``."""
    return int(round(k * 1e9 / rate_hz))


def stamp_ns_to_tick(ns: int, rate_hz: float) -> int:
    """Tick of a stamp (ns), the inverse of :func:`tick_to_stamp_ns`."""
    return int(round(ns * rate_hz / 1e9))


def tick_time(k: int, rate_hz: float) -> float:
    """The core's float time of tick ``k`` (s), exactly ``k * (1.0 / rate_hz)`` as the plant."""
    return k * (1.0 / float(rate_hz))


def stamp_ns(msg) -> int:
    """Stamp (ns) of a stamped message (any object with ``header.stamp.sec/nanosec``)."""
    s = msg.header.stamp
    return s.sec * 1_000_000_000 + s.nanosec
