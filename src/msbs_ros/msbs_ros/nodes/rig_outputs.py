"""What a rig publishes, shared by the emulated plant and the hardware rig node.

Each period: the true pose (first: it is the chain's next link, refilled from a loaned message), the same pose
into the pose batch (observers that need every period), /clock every ``clock_every`` periods, and the true twist
in the rig frame (only while someone subscribes: no chain node takes it).  On events: a touchdown (ERROR, a log
line for the first three and every thousandth, the event message) and the model leaving the operating range
(ERROR, one line, the event, once); the ready message of the start handshake.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from msbs_ros import conversions as cv
from msbs_ros import qos, topics
from msbs_ros.diagnostics import ERROR
from msbs_ros.nodes.base import lost_msg, touchdown_msg
from msbs_ros.nodes.batch import MAX_AGE, PoseBatcher

#: the true twist of a period: (linear (3,) m/s, angular (3,) rad/s), both in the rig frame
Twist = tuple[Sequence[float], Sequence[float]]


class RigOutputs:
    """The truth topics of ``node`` (a :class:`~msbs_ros.nodes.base.GraphNode`) for the rig ``hardware_id``."""

    def __init__(self, node, batch_periods: int, clock_every: int, hardware_id: str) -> None:
        self.node = node
        stream = node.stream_qos()
        self.pose_pub = node.create_chain_publisher(
            PoseStamped, topics.TRUE_POSE, stream, lambda: cv.pose_stamped(0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
            sampled=True)
        self.twist_pub = node.create_publisher(TwistStamped, topics.TRUE_TWIST, stream)
        self.events_pub = node.create_publisher(DiagnosticArray, topics.PLANT_EVENTS, qos.EVENTS)
        self.clock_pub = node.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
        self.ready_pub = node.create_publisher(String, topics.PLANT_READY, qos.EVENTS)
        self.batch = PoseBatcher(node, batch_periods)
        node.create_timer(MAX_AGE, self.batch.flush_stale, clock=node.steady_clock)
        self.clock_every = int(clock_every)
        self.hardware_id = hardware_id
        self.touchdowns = 0
        self.first_touchdown = ''  #: 'surface at t = ... s' of the first touchdown, '' before it
        self.lost = ''  #: the first excursion from the operating range (one line), '' while inside it
        self._twist_msg = cv.twist_stamped(0, (0.0,) * 3, (0.0,) * 3)
        self._clock_msg = Clock()

    def reset(self) -> None:
        """A new epoch: no touchdown, not lost."""
        self.touchdowns, self.first_touchdown, self.lost = 0, '', ''

    def ready(self, run_id: str) -> None:
        self.ready_pub.publish(String(data=run_id))

    def publish(self, k: int, ns: int, pose: Sequence[float] | None) -> None:
        """The state of period ``k`` stamped ``ns``: ``pose`` x, y, z (m), qx, qy, qz, qw in the rig frame (None: a
        rig that does not know it; /clock still runs)."""
        sec, nanosec = divmod(ns, cv.NS)
        if pose is not None:
            m = self.pose_pub.loan()
            m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
            p, o = m.pose.position, m.pose.orientation
            p.x, p.y, p.z, o.x, o.y, o.z, o.w = (float(v) for v in pose[0:7])
            self.pose_pub.publish(m)
            self.batch.add(ns, pose)
        if k % self.clock_every == 0:
            c = self._clock_msg.clock
            c.sec, c.nanosec = sec, nanosec
            self.clock_pub.publish(self._clock_msg)

    def publish_twist(self, ns: int, twist: Callable[[], Twist]) -> None:
        """The true twist stamped ``ns`` (``twist()`` is called only when the topic has a subscriber: no chain node
        takes it, so it goes after the chain's messages of the period)."""
        if not self.twist_pub.get_subscription_count():
            return
        (vx, vy, vz), (wx, wy, wz) = twist()
        tw = self._twist_msg
        tw.header.stamp.sec, tw.header.stamp.nanosec = divmod(ns, cv.NS)
        lin, ang = tw.twist.linear, tw.twist.angular
        lin.x, lin.y, lin.z = float(vx), float(vy), float(vz)
        ang.x, ang.y, ang.z = float(wx), float(wy), float(wz)
        self.twist_pub.publish(tw)

    def touchdown(self, ns: int, surface: str, t: float, position) -> None:
        """The model touched ``surface`` at ``t`` s: ERROR (published at once the first time), the event."""
        node = self.node
        self.touchdowns += 1
        if not self.first_touchdown:
            self.first_touchdown = f'{surface} at t = {t:.3f} s'
        node.health.set_level(ERROR, f'touchdown on the {surface} at t = {t:.4f} s')
        if self.touchdowns <= 3 or self.touchdowns % 1000 == 0:  # a model on the floor bounces at every step
            node.get_logger().error(f'touchdown on the {surface} at t = {t:.6f} s, position {position} '
                                    f'(touchdowns so far: {self.touchdowns})')
        self.events_pub.publish(touchdown_msg(ns, surface, t, position, self.hardware_id))
        if self.touchdowns == 1:
            node.publish_health()  # the ERROR is known at once, not at the next report

    def left_range(self, ns: int, excursion) -> None:
        """The model left the rig's operating range: ERROR, one log line and the 'lost' event, once."""
        if self.lost:
            return
        node = self.node
        self.lost = excursion.describe()
        node.health.set_level(ERROR, f'model lost: {self.lost}')
        node.get_logger().error(f'model lost: {self.lost}')
        self.events_pub.publish(lost_msg(ns, excursion, self.hardware_id))
        node.publish_health()

    def health_values(self) -> dict[str, str]:
        out = {'touchdowns': str(self.touchdowns)}
        if self.first_touchdown:
            out['first touchdown'] = self.first_touchdown
        if self.lost:
            out['model lost'] = self.lost
        return out
