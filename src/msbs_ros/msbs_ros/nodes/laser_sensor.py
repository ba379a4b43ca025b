"""laser_sensor node: msbs_core's LaserSensor behind ROS topics.

On each true pose (stamped t_k) it samples the sensor (noise from its own seeded generator, quantisation,
latency, rate) and publishes the measured pose stamped with the period it is delivered in; a period without a
due sample is announced on ``no_sample`` so the controller steps anyway.  With a latency of at least one sample
the output for period k + 1 is known once the pose of period k is read, so it is published right then
(``pipeline``); same messages and stamps, earlier.
"""
from __future__ import annotations

import math

from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from msbs_core.components import rotation
from msbs_core.components.sensor import NOT_KNOWN
from msbs_core.errors import InputError
from msbs_core.sim.builders import build_sensor
from std_msgs.msg import Header

from msbs_ros import conversions as cv
from msbs_ros import topics
from msbs_ros.node_defaults import component_defaults
from msbs_ros.nodes.base import GraphNode
from msbs_ros.nodes.spin import run_node
from msbs_ros.params import ParamSpec

NS = cv.NS


def specs() -> tuple[ParamSpec, ...]:
    d = component_defaults('laser_sensor')
    return (
        ParamSpec('rate', d['rate'], 'sample rate', 'Hz', bounds=(1.0, 100_000.0)),
        ParamSpec('noise_std', [float(v) for v in d['noise_std']],
                  '1-sigma noise per axis x, y, z (m), roll, pitch, yaw (rad)', 'm, rad', bounds=(0.0, 0.1), length=6),
        ParamSpec('resolution', [float(v) for v in d['resolution']],
                  'quantisation step per axis (0 = none)', 'm, rad', bounds=(0.0, 0.1), length=6),
        ParamSpec('latency', d['latency'], 'delay from reading to output (rounded to whole samples)', 's',
                  bounds=(0.0, 0.1)),
        ParamSpec('seed', 0, 'run seed: the noise stream is the sensor\'s share of it '
                  '(msbs_core.sim.simulation.component_seeds), as in the in-process run', '', bounds=(0, 2**31 - 1)),
        ParamSpec('pipeline', True, 'publish the next period\'s sample as soon as it is known (latency >= one '
                  'sample)'),
    )


def read_pose(msg: PoseStamped, topic: str) -> tuple[float, ...]:
    """PoseStamped -> (x, y, z, qx, qy, qz, qw) floats; InputError (via conversions) if non-finite / not unit."""
    p, o = msg.pose.position, msg.pose.orientation
    v = (p.x, p.y, p.z, o.x, o.y, o.z, o.w)
    n2 = v[3] * v[3] + v[4] * v[4] + v[5] * v[5] + v[6] * v[6]
    if not (math.isfinite(v[0] + v[1] + v[2]) and abs(n2 - 1.0) < 1e-6):
        cv.pose_from_msg(msg, topic)  # raises the conversions' InputError naming what is wrong
        raise InputError(f'{topic}: pose {v} rejected')
    return v


class LaserSensorNode(GraphNode):
    follows_reset = True

    def __init__(self, **kwargs) -> None:
        super().__init__(topics.LASER_SENSOR, specs(), **kwargs)
        p = self.params
        values = {k: p[k] for k in ('rate', 'noise_std', 'resolution', 'latency')}
        self.sensor = build_sensor(self.node_config('laser_sensor', values), p['seed'])
        # messages refilled per sample (publish serialises them at once; loan() gives one no in-process
        # hand-over still holds); covariance and frame set once
        noise = self.sensor.noise_std
        self.pub = self.create_chain_publisher(PoseWithCovarianceStamped, topics.MEASURED_POSE, self.stream_qos(),
                                               lambda: cv.measured_pose_msg(0, (0.0,) * 6, noise), sampled=True)
        self.tick_pub = self.create_chain_publisher(Header, topics.SENSOR_NO_SAMPLE, self.stream_qos(),
                                                    lambda: cv.header(0))
        self.sub = self.create_chain_subscription(PoseStamped, topics.TRUE_POSE, self.on_pose, self.input_qos())
        self.guard(topics.TRUE_POSE, topics.PLANT)
        self._pipeline = bool(p['pipeline'])
        self.health.values['latency periods'] = str(round(self.sensor.latency / self.dt))
        self._published_ns: int | None = None  #: the last period whose output is out
        self._last_pose: int | None = None  #: period of the last true pose taken
        self._samples = 0
        self._empty = 0

    def on_pose(self, msg: PoseStamped) -> None:
        st = msg.header.stamp
        ns = st.sec * NS + st.nanosec
        k = self.period_of(ns)
        if k is None:
            self.reject('poses rejected', f'{topics.TRUE_POSE}: stamp {ns * 1e-9:.9f} s is off the period grid')
            return
        if not self.in_sequence(self._last_pose, k):  # the cheap test first: a flood is never parsed
            self.health.count('poses out of sequence')  # a duplicate, a jump ahead or a stray: never used
            return
        try:
            v = read_pose(msg, topics.TRUE_POSE)
        except InputError as exc:
            self.reject('poses rejected', str(exc))
            return
        self.count_skipped(self._last_pose, k)
        self._last_pose = k
        pose = (v[0], v[1], v[2], *rotation.rpy_from_quat_s(v[3], v[4], v[5], v[6]))
        y = self.sensor.sample_tuple(self.core_time(ns), pose)
        if self._published_ns is None or ns > self._published_ns:
            self._emit(ns, y)  # not known ahead (first period, or no pipelining)
        if self._pipeline:
            nxt = ns + self.dt_ns
            ahead = self.sensor.peek(self.core_time(nxt))
            if ahead is not NOT_KNOWN:
                self._emit(nxt, ahead)

    def on_reset(self) -> None:
        """A new epoch: the noise stream from its seed again, an empty latency buffer, poses from period 0."""
        self.sensor.reset()
        self._published_ns = self._last_pose = None

    def _emit(self, ns: int, y: tuple[float, ...] | None) -> None:
        self._published_ns = ns
        if y is None:
            self._empty += 1
            tick = self.tick_pub.loan()
            tick.stamp.sec, tick.stamp.nanosec = divmod(ns, NS)
            self.tick_pub.publish(tick)
            return
        m = self.pub.loan()
        stamp = m.header.stamp
        stamp.sec, stamp.nanosec = divmod(ns, NS)
        pose = m.pose.pose
        p, o = pose.position, pose.orientation
        p.x, p.y, p.z, o.x, o.y, o.z, o.w = y
        self.pub.publish(m)
        self._samples += 1

    def update_health(self) -> None:
        self.health.counters['samples'] = self._samples
        self.health.counters['periods without sample'] = self._empty
        self.health.values['pipelined'] = str(self._pipeline)
        if self._published_ns is not None:
            self.health.values['last stamp [s]'] = f'{self._published_ns * 1e-9:.6f}'
        self.finish_health('sampling' if self._samples else 'waiting for the plant')


def main(args=None) -> int:
    return run_node(LaserSensorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
