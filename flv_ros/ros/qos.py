"""QoS profiles of the graph's topics.

The 500 Hz loop topics are reliable, volatile, keep-last with a deep queue, so that a
stall shorter than ``qos_depth`` ticks loses nothing; ``/clock`` and ``/diagnostics``
are reliable keep-last with their own depths.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def loop_qos(depth: int) -> QoSProfile:
    """QoS of the fixed-rate sample topics: reliable, volatile, keep-last ``depth``."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=int(depth),
        reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
    )


CLOCK_PUBLISH_DEPTH = 1000  # the plant's /clock history: a recorder stalled for up to
# this many ticks still gets every tick (keep-last 10 lost ~2 % of a lockstep run's ticks
# in a recorder that also took the controller's 500 Hz frequency topic)


def clock_qos(depth: int = 10) -> QoSProfile:
    """QoS of ``/clock`` (reliable keep-last ``depth``, volatile; rclpy's time source
    reads best effort).  Readers keep the last 10; the plant publishes with
    :data:`CLOCK_PUBLISH_DEPTH`."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def diagnostics_qos() -> QoSProfile:
    """QoS of ``/diagnostics`` (reliable keep-last 100, volatile)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
