"""The pose batch (nodes/batch.py): every period published exactly once, in order, a batch per run of consecutive
periods; a discontinuity (a reset to t = 0, a skipped period) starts a batch of its own with the pose that broke
the run in it (it was once appended to the batch just published, and a reset's first period was lost)."""
from __future__ import annotations

import pytest
from msbs_ros.nodes.batch import PoseBatcher

DT_NS = 1_000_000


class _Publisher:
    def __init__(self) -> None:
        self.sent: list[tuple[int, list[float]]] = []

    def publish(self, msg) -> None:
        ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        self.sent.append((ns, [p.position.x for p in msg.poses]))

    def get_subscription_count(self) -> int:
        return 1


class _Node:
    """What PoseBatcher asks of its node: a publisher, the period and the time mode."""

    dt_ns = DT_NS

    def __init__(self, lockstep: bool) -> None:
        self.lockstep = lockstep
        self.mode = 'lockstep' if lockstep else 'realtime'
        self.pub = _Publisher()

    def create_publisher(self, *_args):
        return self.pub


def _pose(k: int, epoch: int = 0) -> tuple[float, ...]:
    return (k + 1000.0 * epoch, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


def _periods(sent) -> list[int]:
    """Each published pose's period (from its batch's stamp and its place), in publication order."""
    return [ns // DT_NS + i for ns, xs in sent for i, _ in enumerate(xs)]


@pytest.mark.parametrize('stale_before_reset', [True, False])
def test_a_reset_starts_a_batch_with_period_0_whether_or_not_the_last_one_was_flushed(stale_before_reset):
    node = _Node(lockstep=True)
    batch = PoseBatcher(node, every=10, max_age=3600.0)
    for k in range(0, 17):  # period 0 .. 16: one full batch, seven waiting
        batch.add(k * DT_NS, _pose(k))
    if stale_before_reset:
        batch.flush()  # what flush_stale does once the seven are max_age old
    for k in range(0, 12):  # the new epoch from period 0
        batch.add(k * DT_NS, _pose(k, epoch=1))
    batch.flush()
    sent = node.pub.sent
    assert _periods(sent) == [*range(17), *range(12)]
    assert [x for _, xs in sent for x in xs] == [_pose(k)[0] for k in range(17)] + [_pose(k, 1)[0] for k in range(12)]
    assert [len(xs) for _, xs in sent] == [10, 7, 10, 2]


def test_a_skipped_period_starts_a_new_batch_and_loses_no_pose():
    node = _Node(lockstep=False)
    batch = PoseBatcher(node, every=4, max_age=3600.0)
    taken = [0, 1, 2, 5, 6, 7, 8, 9, 12]
    for k in taken:
        batch.add(k * DT_NS, _pose(k))
    batch.flush()
    assert _periods(node.pub.sent) == taken
    assert [x for _, xs in node.pub.sent for x in xs] == [float(k) for k in taken]
