"""The in-process hand-over of chain messages (msbs_ros.nodes.local_bus), without a graph: routing at bind, the
DDS copy only where it is wanted, lockstep order, realtime latest value, loaned messages; the nodes' run config."""
from __future__ import annotations

import pytest
from msbs_ros.nodes.local_bus import ChainPublisher, ChainSubscription, LocalBus
from msbs_ros.qos import REALTIME_DEPTH


class FakeDds:
    """rclpy's publisher or subscription, as far as the bus uses it."""

    def __init__(self, topic: str, matched: int = 0) -> None:
        self.topic_name = topic
        self.matched = matched
        self.published: list[object] = []

    def publish(self, msg) -> None:
        self.published.append(msg)

    def get_subscription_count(self) -> int:
        return self.matched

    def get_publisher_count(self) -> int:
        return self.matched


class FakeNode:
    def __init__(self, name: str) -> None:
        self.name = name
        self.chain_publishers: list[ChainPublisher] = []
        self.chain_subscriptions: list[ChainSubscription] = []
        self.destroyed: list[object] = []
        self.in_process: dict[str, list[str]] = {}

    def get_name(self) -> str:
        return self.name

    def destroy_subscription(self, sub) -> None:
        self.destroyed.append(sub)


class Msg:
    def __init__(self, k: int = 0) -> None:
        self.k = k


def _pair(lockstep: bool, outside: int = 0, template=None):
    """A publisher node and a subscriber node on /chain, bound by a bus; (bus, pub, sub, received, dds pub)."""
    a, b = FakeNode('a'), FakeNode('b')
    dds_pub = FakeDds('/chain', matched=outside)
    pub = ChainPublisher(dds_pub, lockstep, template)
    a.chain_publishers.append(pub)
    received: list[int] = []
    sub = ChainSubscription(b, FakeDds('/chain'), lambda m: received.append(m.k), lockstep)
    b.chain_subscriptions.append(sub)
    bus = LocalBus()
    assert bus.bind([a, b]) == {'/chain': ['b']}
    assert b.destroyed and sub.dds is None  # no second copy through DDS
    assert a.in_process == b.in_process == {'/chain': ['b']}
    return bus, pub, sub, received, dds_pub


def test_lockstep_hands_over_every_message_in_order_and_keeps_the_dds_copy():
    bus, pub, sub, received, dds_pub = _pair(lockstep=True)
    for k in range(5):
        pub.publish(Msg(k))
    assert received == []  # delivery is the spin loop's, never inside publish
    assert bus.deliver() is False
    assert received == [0, 1, 2, 3, 4]
    assert [m.k for m in dds_pub.published] == [0, 1, 2, 3, 4]  # transient-local history for late observers
    assert sub.get_publisher_count() == 1 and pub.get_subscription_count() == 1


def test_realtime_keeps_the_newest_and_publishes_to_dds_only_for_outside_readers():
    bus, pub, sub, received, dds_pub = _pair(lockstep=False)
    for k in range(5):
        pub.publish(Msg(k))
    bus.deliver()
    assert received == list(range(5 - REALTIME_DEPTH, 5))  # latest value: the older ones were superseded
    assert sub.superseded == 5 - REALTIME_DEPTH
    assert dds_pub.published == []  # nobody outside the process listens
    dds_pub.matched = 1
    pub.publish(Msg(9))
    assert [m.k for m in dds_pub.published] == [9]


def test_a_callback_that_publishes_goes_to_the_next_round_and_rounds_are_bounded():
    a = FakeNode('a')
    pub = ChainPublisher(FakeDds('/ring'), True)
    a.chain_publishers.append(pub)
    seen: list[int] = []

    def echo(m):  # a ring of one: every message makes the next one
        seen.append(m.k)
        pub.publish(Msg(m.k + 1))
    a.chain_subscriptions.append(ChainSubscription(a, FakeDds('/ring'), echo, True))
    bus = LocalBus()
    bus.bind([a])
    pub.publish(Msg(0))
    assert bus.deliver() is True  # still queued: the executor gets its turn
    assert seen == list(range(LocalBus.ROUNDS))


def test_a_loaned_message_is_never_one_still_queued_and_republishing_a_queued_one_is_refused():
    bus, pub, _, received, _ = _pair(lockstep=True, template=Msg)
    first = pub.loan()
    first.k = 1
    pub.publish(first)
    second = pub.loan()
    assert second is not first  # first is still queued: its content must not change
    with pytest.raises(RuntimeError, match='/chain: a message still queued'):
        pub.publish(first)
    second.k = 2
    pub.publish(second)
    bus.deliver()
    assert received == [1, 2]
    assert pub.loan() is first  # both delivered: the pool is reused, nothing new is built


def test_without_a_local_publisher_the_subscription_keeps_its_dds_reader():
    b = FakeNode('b')
    dds_sub = FakeDds('/chain', matched=1)
    sub = ChainSubscription(b, dds_sub, lambda m: None, True)
    b.chain_subscriptions.append(sub)
    assert LocalBus().bind([b]) == {}
    assert sub.dds is dds_sub and not b.destroyed
    assert sub.get_publisher_count() == 1
    # unbound publisher: plain rclpy behaviour
    dds_pub = FakeDds('/other')
    pub = ChainPublisher(dds_pub, False)
    pub.publish(Msg(3))
    assert [m.k for m in dds_pub.published] == [3]


def test_the_run_config_follows_msbs_sim_config_cached_by_its_file(tmp_path, monkeypatch):
    from msbs_ros import node_defaults

    a, b = tmp_path / 'a.yaml', tmp_path / 'b.yaml'
    a.write_text('control:\n  rate: 500.0\n')
    b.write_text('control:\n  rate: 250.0\n')
    monkeypatch.setenv('MSBS_SIM_CONFIG', str(a))
    assert node_defaults.run_config()['control']['rate'] == 500.0
    monkeypatch.setenv('MSBS_SIM_CONFIG', str(b))
    assert node_defaults.run_config()['control']['rate'] == 250.0  # not the first file's, cached under None
    monkeypatch.setenv('MSBS_SIM_CONFIG', str(a))
    assert node_defaults.run_config() is node_defaults.run_config(str(a))  # one cache entry per resolved file
