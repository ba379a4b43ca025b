"""The pose batch read back as per-period poses (msbs_ros.bag.analyze.unbatch): poses[i] of a batch stamped t is
the pose of t + i dt, dt read from consecutive batches (a partial batch, a reset back to t = 0 and a gap do not
confuse it), each period once, the batch's log time kept."""
from __future__ import annotations

from types import SimpleNamespace

from msbs_ros.bag.analyze import batch_period_ns, epoch_bounds, unbatch

DT = 1_000_000


def _batch(k0: int, n: int, dt: int = DT):
    ns = k0 * dt
    poses = [SimpleNamespace(position=SimpleNamespace(x=float(k0 + i))) for i in range(n)]
    return SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=ns // 10**9, nanosec=ns % 10**9)),
                           poses=poses)


def _ns(m) -> int:
    return m.header.stamp.sec * 10**9 + m.header.stamp.nanosec


def test_every_period_once_at_its_stamp():
    batches = [(100 + j, _batch(k0, n)) for j, (k0, n) in enumerate([(0, 10), (10, 10), (20, 3), (23, 10)])]
    out = unbatch(batches)
    assert [_ns(m) for _, m in out] == [k * DT for k in range(33)]
    assert [m.pose.position.x for _, m in out] == [float(k) for k in range(33)]
    assert [log for log, _ in out[:10]] == [100] * 10 and out[-1][0] == 103


def test_the_period_survives_a_reset_and_a_gap_and_other_rates():
    dt = 2_000_000  # a 500 Hz rig
    batches = [_batch(0, 10, dt), _batch(10, 7, dt), _batch(0, 10, dt), _batch(10, 10, dt), _batch(40, 10, dt)]
    assert batch_period_ns(batches) == dt
    out = unbatch([(i, b) for i, b in enumerate(batches)])
    stamps = [_ns(m) * 1e-9 for _, m in out]
    assert len(out) == 47 and epoch_bounds([log for log, _ in out], stamps) == [0, 17]


def test_one_batch_alone_takes_the_run_configurations_rate():
    assert batch_period_ns([_batch(0, 10)]) == DT  # the shipped config's 1 kHz
