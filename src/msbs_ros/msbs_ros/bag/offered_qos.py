"""QoS between rclpy and the bag: offered profiles as rosbag2 records them, and the profiles record/play use."""
from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import Any

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

__all__ = ['message_class', 'play_qos', 'qos_from_rclpy', 'subscription_qos']

#: depth of the recorder's subscriptions: deep enough that a burst never overwrites an unread sample
RECORD_DEPTH = 1000


def _time(duration: Any) -> QosTime:
    ns = int(duration.nanoseconds)
    return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def qos_from_rclpy(profile: Any) -> Qos:
    """A publisher's rclpy ``QoSProfile`` (from ``get_publishers_info_by_topic``) as rosbags' ``Qos``."""
    return Qos(QosHistory(int(profile.history)), int(profile.depth), QosReliability(int(profile.reliability)),
               QosDurability(int(profile.durability)), _time(profile.deadline), _time(profile.lifespan),
               QosLiveliness(int(profile.liveliness)), _time(profile.liveliness_lease_duration),
               bool(profile.avoid_ros_namespace_conventions))


def subscription_qos(offered: Sequence[Qos]) -> Any:
    """The recorder's subscription profile, adapted to the offers like rosbag2 does.

    Reliable only if every publisher is reliable (a reliable reader does not match a best-effort writer),
    transient-local only if every publisher is (so latched samples are recorded too), keep-last with a deep
    queue so nothing is overwritten before the callback has written it.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    reliable = bool(offered) and all(q.reliability == QosReliability.RELIABLE for q in offered)
    latched = bool(offered) and all(q.durability == QosDurability.TRANSIENT_LOCAL for q in offered)
    depth = max([RECORD_DEPTH, *(q.depth for q in offered)])
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def play_qos(offered: Sequence[Qos]) -> Any:
    """The player's publisher profile: the first recorded offer (rosbag2's choice), keep-last, depth >= 10."""
    from rclpy.duration import Duration
    from rclpy.qos import (
        DurabilityPolicy,
        HistoryPolicy,
        LivelinessPolicy,
        QoSProfile,
        ReliabilityPolicy,
    )

    if not offered:
        return QoSProfile(depth=100)
    q = offered[0]

    def dur(t: QosTime) -> Duration:
        return Duration(nanoseconds=t.sec * 1_000_000_000 + t.nsec)

    def known(value: int, enum: Any, default: Any) -> Any:
        try:
            return enum(value)
        except ValueError:
            return default

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=max(10, q.depth),
        reliability=known(q.reliability.value, ReliabilityPolicy, ReliabilityPolicy.RELIABLE)
        if q.reliability in (QosReliability.RELIABLE, QosReliability.BEST_EFFORT) else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if q.durability == QosDurability.TRANSIENT_LOCAL
        else DurabilityPolicy.VOLATILE,
        deadline=dur(q.deadline), lifespan=dur(q.lifespan),
        liveliness=known(q.liveliness.value, LivelinessPolicy, LivelinessPolicy.SYSTEM_DEFAULT)
        if q.liveliness != QosLiveliness.UNKNOWN else LivelinessPolicy.SYSTEM_DEFAULT,
        liveliness_lease_duration=dur(q.liveliness_lease_duration))


def message_class(msgtype: str) -> type:
    """The rclpy message class of ``pkg/msg/Name``; ``LookupError`` if that package is not installed."""
    parts = msgtype.split('/')
    if len(parts) != 3 or not all(parts):
        raise LookupError(f'{msgtype!r} is not a pkg/msg/Name type')
    try:
        return getattr(importlib.import_module(f'{parts[0]}.{parts[1]}'), parts[2])
    except (ImportError, AttributeError):
        raise LookupError(f'message type {msgtype} is not installed') from None
