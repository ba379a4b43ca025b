"""The true pose of consecutive periods in one message, for observers that need every period.

The experiment driver's result (and anything else that must hold every period) reads :data:`topics.POSE_BATCH`
instead of the 1 kHz pose stream, so it costs the chain one message per ``every`` periods: a
``geometry_msgs/PoseArray`` whose header stamp is that of ``poses[0]`` and whose ``poses[i]`` is the pose of the
period i after it.  A batch is published when it is full, when the next pose is not the next period (a reset to
t = 0), and by :meth:`PoseBatcher.flush_stale` when its first pose is older than ``max_age`` of wall clock (a
paused, stalled or ending run still delivers its last periods).
"""
from __future__ import annotations

import time
from collections.abc import Sequence

from geometry_msgs.msg import Pose, PoseArray

from msbs_ros import conversions as cv
from msbs_ros import qos, topics

#: s of wall clock after which a partial batch is published anyway
MAX_AGE = 0.02


class PoseBatcher:
    """Collects the poses a node publishes per period and publishes them ``every`` at a time on the pose batch."""

    def __init__(self, node, every: int, max_age: float = MAX_AGE) -> None:
        self.pub = node.create_publisher(PoseArray, topics.POSE_BATCH, qos.profile('batch', node.mode))
        self.every = max(1, int(every))
        self.max_age = max_age
        self.dt_ns = node.dt_ns
        self._always = node.lockstep  #: lockstep: transient-local history for an observer matching late
        self._rows: list[Sequence[float]] = []
        self._first_ns = 0
        self._since = 0.0
        self._full = PoseArray()  #: refilled for every full batch (publish serialises it at once)
        self._full.header.frame_id = topics.RIG_FRAME
        self._full.poses = [Pose() for _ in range(self.every)]
        self.batches = 0

    def add(self, ns: int, x7: Sequence[float]) -> None:
        """The pose (x, y, z, qx, qy, qz, qw) of the period stamped ``ns``."""
        if self._rows and ns != self._first_ns + len(self._rows) * self.dt_ns:
            self.flush()  # not the next period: a new epoch (or a skipped one) starts a batch of its own
        rows = self._rows  # after a flush, the new batch's list
        if not rows:
            self._first_ns, self._since = ns, time.monotonic()
        rows.append(x7)
        if len(rows) >= self.every:
            self.flush()

    def flush_stale(self) -> None:
        if self._rows and time.monotonic() - self._since >= self.max_age:
            self.flush()

    def flush(self) -> None:
        rows, self._rows = self._rows, []
        if not rows or not (self._always or self.pub.get_subscription_count() > 0):
            return
        if len(rows) == self.every:
            msg = self._full
            poses = msg.poses
        else:
            msg = PoseArray()
            msg.header.frame_id = topics.RIG_FRAME
            poses = [Pose() for _ in rows]
            msg.poses = poses
        sec, nanosec = divmod(self._first_ns, cv.NS)
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        for pose, x in zip(poses, rows, strict=True):
            p, o = pose.position, pose.orientation
            p.x, p.y, p.z, o.x, o.y, o.z, o.w = x[0:7]
        self.pub.publish(msg)
        self.batches += 1
