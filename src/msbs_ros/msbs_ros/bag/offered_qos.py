"""QoS between rclpy and the bag: offered profiles as rosbag2 records them, and the profiles record/play use."""
from __future__ import annotations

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

__all__ = ['dump_qos', 'parse_qos', 'play_qos', 'qos_from_rclpy', 'subscription_qos']

#: depth of the recorder's subscriptions: deep enough that a burst never overwrites an unread sample
RECORD_DEPTH = 1000


def _time(duration: Any) -> QosTime:
    ns = int(duration.nanoseconds)
    return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def dump_qos(profiles: Sequence[Qos]) -> list[dict]:
    """Offered profiles in rosbag2's metadata version 9 layout (``rosbag2_storage/qos.cpp``, version >= 9)."""
    def t(v: QosTime) -> dict:
        return {'sec': v.sec, 'nsec': v.nsec}
    return [{'history': q.history.name.lower(), 'depth': q.depth, 'reliability': q.reliability.name.lower(),
             'durability': q.durability.name.lower(), 'deadline': t(q.deadline), 'lifespan': t(q.lifespan),
             'liveliness': q.liveliness.name.lower(), 'liveliness_lease_duration': t(q.liveliness_lease_duration),
             'avoid_ros_namespace_conventions': bool(q.avoid_ros_namespace_conventions)} for q in profiles]


def parse_qos(profiles: Any) -> list[Qos]:
    """Offered profiles from metadata (a list of mappings, or its YAML text); unknown policies become UNKNOWN.

    Raises ``ValueError`` naming the problem if the text is not YAML or not a list of mappings.
    """
    if isinstance(profiles, str):
        if not profiles.strip():
            return []
        from ruamel.yaml import YAML
        from ruamel.yaml.error import YAMLError
        try:
            profiles = YAML(typ='safe', pure=True).load(profiles)
        except YAMLError as exc:
            raise ValueError(f'offered_qos_profiles is not YAML: {exc}'.splitlines()[0]) from None
    if not profiles:
        return []
    if not isinstance(profiles, list) or not all(isinstance(p, dict) for p in profiles):
        raise ValueError('offered_qos_profiles is not a list of QoS mappings')

    def enum(cls: Any, value: Any) -> Any:
        try:
            return cls(value) if isinstance(value, int) else cls[str(value).upper()]
        except (KeyError, ValueError):
            return cls.UNKNOWN

    def t(value: Any) -> QosTime:
        if isinstance(value, dict):
            try:
                return QosTime(int(value.get('sec', 0)), int(value.get('nsec', 0)))
            except (TypeError, ValueError):
                pass
        return QosTime(0, 0)

    out = []
    for p in profiles:
        try:
            depth = int(p.get('depth', 0))
        except (TypeError, ValueError):
            depth = 0
        out.append(Qos(enum(QosHistory, p.get('history')), depth, enum(QosReliability, p.get('reliability')),
                       enum(QosDurability, p.get('durability')), t(p.get('deadline')), t(p.get('lifespan')),
                       enum(QosLiveliness, p.get('liveliness')), t(p.get('liveliness_lease_duration')),
                       bool(p.get('avoid_ros_namespace_conventions', False))))
    return out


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


def _same_offer(a: Qos, b: Qos) -> bool:
    """rosbag2's all_profiles_effectively_same: history and lifespan do not count."""
    return (a.reliability, a.durability, a.deadline, a.liveliness, a.liveliness_lease_duration) == \
        (b.reliability, b.durability, b.deadline, b.liveliness, b.liveliness_lease_duration)


def play_qos(offered: Any) -> tuple[Any, bool]:
    """The player's publisher profile and whether the recorded offers differed (rosbag2 Jazzy's rule).

    No offer: the default profile (reliable, volatile, keep last 10). All offers effectively the same: the first
    with the default history (keep last 10). Offers that differ: the default profile (the caller warns).
    ``offered``: ``Qos`` records or their metadata mappings.
    """
    from rclpy.duration import Duration
    from rclpy.qos import (
        DurabilityPolicy,
        HistoryPolicy,
        LivelinessPolicy,
        QoSProfile,
        ReliabilityPolicy,
    )

    profiles = [q if isinstance(q, Qos) else parse_qos([q])[0] for q in (offered or [])]
    default = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10)
    if not profiles:
        return default, False
    q = profiles[0]
    if not all(_same_offer(q, other) for other in profiles[1:]):
        return default, True

    def dur(t: QosTime) -> Duration:
        return Duration(nanoseconds=t.sec * 1_000_000_000 + t.nsec)

    def known(value: int, enum: Any, default: Any) -> Any:
        try:
            return enum(value)
        except ValueError:
            return default

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=10,
        reliability=known(q.reliability.value, ReliabilityPolicy, ReliabilityPolicy.RELIABLE)
        if q.reliability in (QosReliability.RELIABLE, QosReliability.BEST_EFFORT) else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if q.durability == QosDurability.TRANSIENT_LOCAL
        else DurabilityPolicy.VOLATILE,
        deadline=dur(q.deadline), lifespan=dur(q.lifespan),
        liveliness=known(q.liveliness.value, LivelinessPolicy, LivelinessPolicy.SYSTEM_DEFAULT)
        if q.liveliness != QosLiveliness.UNKNOWN else LivelinessPolicy.SYSTEM_DEFAULT,
        liveliness_lease_duration=dur(q.liveliness_lease_duration)), False
