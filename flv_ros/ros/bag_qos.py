"""QoS conversions between rclpy and rosbags (the only module here importing rclpy).

Offered QoS of a publisher, as rclpy's ``get_publishers_info_by_topic`` reports it,
is stored as rosbags :class:`~rosbags.interfaces.Qos` (history ``unknown`` and depth 0,
exactly as rosbag2 records them: DDS does not tell a reader the writer's history).
"""

from __future__ import annotations

from collections.abc import Sequence

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

INFINITE_NS = 9_223_372_036_854_775_807  # RMW_DURATION_INFINITE


def _time(d: Duration) -> QosTime:
    ns = int(d.nanoseconds)
    if ns >= INFINITE_NS:
        return QosTime(9_223_372_036, 854_775_807)
    return QosTime(*divmod(ns, 1_000_000_000))


def _duration(t: QosTime) -> Duration:
    ns = t.sec * 1_000_000_000 + t.nsec
    return Duration(nanoseconds=min(ns, INFINITE_NS))


def _enum(target, policy) -> object:
    try:
        return target[policy.name]
    except KeyError:
        return target["UNKNOWN"]


def to_bag_qos(profile: QoSProfile) -> Qos:
    """rosbags ``Qos`` of an rclpy profile (enum members matched by name)."""
    return Qos(
        history=_enum(QosHistory, HistoryPolicy(profile.history)),
        depth=int(profile.depth),
        reliability=_enum(QosReliability, ReliabilityPolicy(profile.reliability)),
        durability=_enum(QosDurability, DurabilityPolicy(profile.durability)),
        deadline=_time(profile.deadline),
        lifespan=_time(profile.lifespan),
        liveliness=_enum(QosLiveliness, LivelinessPolicy(profile.liveliness)),
        liveliness_lease_duration=_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def offered_to_subscription(offered: Sequence[Qos], *, depth: int) -> QoSProfile:
    """A subscription profile compatible with every offered profile (rosbag2's rule).

    Reliable only if every publisher is reliable, transient-local only if every one is;
    history keep-last with ``depth``.
    """
    reliable = bool(offered) and all(q.reliability == QosReliability.RELIABLE for q in offered)
    latched = bool(offered) and all(
        q.durability == QosDurability.TRANSIENT_LOCAL for q in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                    else DurabilityPolicy.VOLATILE),
    )


def to_publisher_qos(offered: Sequence[Qos], *, depth: int) -> QoSProfile:
    """A replay publisher profile reproducing the recorded offer (first profile)."""
    if not offered:
        return QoSProfile(depth=depth)
    q = offered[0]
    rel = (ReliabilityPolicy.BEST_EFFORT if q.reliability == QosReliability.BEST_EFFORT
           else ReliabilityPolicy.RELIABLE)
    dur = (DurabilityPolicy.TRANSIENT_LOCAL if q.durability == QosDurability.TRANSIENT_LOCAL
           else DurabilityPolicy.VOLATILE)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=rel,
                      durability=dur)


def from_contract(spec: dict, *, depth: int) -> QoSProfile:
    """Subscription profile from a contract QoS entry (``reliability``, ``durability``)."""
    rel = str(spec.get("reliability", "reliable")).lower().replace("-", "_")
    dur = str(spec.get("durability", "volatile")).lower().replace("-", "_")
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=(ReliabilityPolicy.BEST_EFFORT if rel == "best_effort"
                     else ReliabilityPolicy.RELIABLE),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if dur == "transient_local"
                    else DurabilityPolicy.VOLATILE),
    )


__all__ = ["to_bag_qos", "offered_to_subscription", "to_publisher_qos", "from_contract",
           "_duration"]
