"""laser_sensor node: msbs_core.sim.sensor.LaserSensor behind ROS topics.

On each true pose of the plant it calls ``sample(t, pose)`` (noise from the sensor's own seeded generator,
quantisation, latency buffer, sample rate) and publishes the measured pose with covariance diag(noise_std^2).
The stamp is the period the sample is delivered in (the reading inside is ``latency`` older, as the core models
it).  In lockstep, a period without a due sample is announced on ``/msbs/sensor/no_sample`` so the controller
steps anyway (with no new measurement), exactly as the in-process loop does.
"""
from __future__ import annotations

from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from msbs_core.errors import InputError
from msbs_core.sim import rotation
from std_msgs.msg import Header

from msbs_ros import conversions as cv
from msbs_ros import interfaces
from msbs_ros.core_config import component_defaults, simulation
from msbs_ros.diagnostics import OK, WARN
from msbs_ros.nodes.base import GraphNode, run_node
from msbs_ros.params import ParamSpec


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
    )


class LaserSensorNode(GraphNode):
    def __init__(self) -> None:
        super().__init__(interfaces.LASER_SENSOR, specs())
        p = self.params
        values = {k: p[k] for k in ('rate', 'noise_std', 'resolution', 'latency')}
        self.sensor = simulation('laser_sensor', values, seed=p['seed']).sensor
        self.pub = self.create_publisher(PoseWithCovarianceStamped, interfaces.MEASURED_POSE, self.stream_qos())
        self.tick_pub = self.create_publisher(Header, interfaces.SENSOR_NO_SAMPLE, self.stream_qos())
        self.sub = self.create_subscription(PoseStamped, interfaces.TRUE_POSE, self.on_pose, self.stream_qos())
        self._first = True

    def on_pose(self, msg: PoseStamped) -> None:
        ns = cv.stamp_to_ns(msg.header.stamp)
        try:
            position, q = cv.pose_from_msg(msg, interfaces.TRUE_POSE)
        except InputError as exc:
            self.health.count('poses rejected')
            self.health.set_level(WARN, str(exc))
            return
        if self._first and not self.lockstep:
            self._origin_ns = ns  # the sensor's sample schedule starts with the plant's first state
        self._first = False
        pose = (float(position[0]), float(position[1]), float(position[2]), *rotation.rpy_from_quat_s(*q))
        y = self.sensor.sample_tuple(self.core_time(ns), pose)
        if y is None:
            self.health.count('periods without sample')
            if self.lockstep:
                self.tick_pub.publish(cv.header(ns))
            return
        self.pub.publish(cv.measured_pose_msg(ns, y, self.sensor.noise_std))
        self.health.count('samples')

    def update_health(self) -> None:
        if self.health.level != WARN:
            self.health.set_level(OK, 'sampling' if self.health.counters['samples'] else 'waiting for the plant')


def main(args=None) -> int:
    return run_node(LaserSensorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
