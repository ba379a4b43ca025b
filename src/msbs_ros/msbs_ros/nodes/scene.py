"""scene node: the rig for RViz and Foxglove, as ``visualization_msgs/MarkerArray`` (msbs_core.sim.scene's shapes).

At ``display_rate`` (wall clock) it takes the newest true pose, measured pose and coil currents and publishes the
whole scene stamped with the true pose's stamp (transient local, depth 1: a late viewer gets the newest scene).
The 1 kHz streams are read by sampling readers (best effort, depth 1, on a node the executor does not spin), so
the middleware keeps only the newest message and Python touches 30 a second, not 3000.  Sampling starts after
the plant's ready message, so the plant's start checks see the loop's nodes only.
"""
from __future__ import annotations

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point, PoseStamped, PoseWithCovarianceStamped
from msbs_core.errors import InputError
from msbs_core.sim.scene import Shape, scene_builder
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String
from visualization_msgs.msg import Marker, MarkerArray

from msbs_ros import conversions as cv
from msbs_ros import qos, topics
from msbs_ros.nodes.base import GraphNode
from msbs_ros.nodes.spin import run_node
from msbs_ros.params import ParamSpec


def specs() -> tuple[ParamSpec, ...]:
    return (
        ParamSpec('display_rate', 30.0, 'scene publication rate (wall clock)', 'Hz', bounds=(0.1, 1000.0)),
        ParamSpec('show_measured', True, 'draw the measured pose as a translucent ghost'),
        ParamSpec('run_id', '', 'the launch\'s run id: sample once the plant with this id is ready (\'\': any)'),
    )


_KINDS = {'cylinder': Marker.CYLINDER, 'sphere': Marker.SPHERE, 'text': Marker.TEXT_VIEW_FACING,
          'wire_box': Marker.LINE_LIST}
#: m, line width of a wire box
LINE_WIDTH = 0.002


def box_edges(size: np.ndarray) -> list[Point]:
    """The 12 edges of a box of full edge lengths ``size`` (3,) m centred on the origin, as LINE_LIST points."""
    h = np.asarray(size, dtype=float) / 2.0
    corners = [np.array([sx, sy, sz]) * h for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    points = []
    for i, a in enumerate(corners):
        for b in corners[i + 1:]:
            if np.count_nonzero(a != b) == 1:  # neighbours differ in one coordinate
                points += [Point(x=float(a[0]), y=float(a[1]), z=float(a[2])),
                           Point(x=float(b[0]), y=float(b[1]), z=float(b[2]))]
    return points


def to_marker(shape: Shape, marker_id: int, stamp, frame_id: str = topics.RIG_FRAME,
              marker: Marker | None = None) -> Marker:
    """One shape -> one Marker (ns = its group, id stable per shape name); ``marker``: a Marker of the same shape
    to update in place (a frame reuses last frame's markers: building one costs more than the physics of a period)."""
    m = marker if marker is not None else Marker()
    m.header.stamp = stamp
    if marker is None:
        m.header.frame_id = frame_id
        m.ns, m.id, m.type, m.action = shape.group, marker_id, _KINDS[shape.kind], Marker.ADD
        if shape.kind == 'wire_box':
            m.points = box_edges(shape.size)
            m.scale.x = LINE_WIDTH
        else:
            m.scale.x, m.scale.y, m.scale.z = (float(v) for v in shape.size)
    p, o = m.pose.position, m.pose.orientation
    p.x, p.y, p.z = (float(v) for v in shape.position)
    o.x, o.y, o.z, o.w = (float(v) for v in shape.orientation)
    c = m.color
    c.r, c.g, c.b, c.a = (float(v) for v in shape.color)
    m.text = shape.text
    return m


class SceneNode(GraphNode):
    follows_reset = True

    def __init__(self, **kwargs) -> None:
        super().__init__(topics.SCENE_NODE, specs(), **kwargs)
        self.builder = scene_builder(self.node_config('plant'))
        self.coils = [c.name for c in self.builder.rig.coils]
        self.scene_pub = self.create_publisher(MarkerArray, topics.SCENE, qos.SCENE)
        self.create_subscription(DiagnosticArray, topics.PLANT_EVENTS, self.on_events, qos.EVENTS)
        self.create_subscription(Float64, topics.CURRENT_LIMIT, self.on_limit, qos.EVENTS)
        self.create_subscription(String, topics.PLANT_READY, self.on_ready, qos.EVENTS)
        self.touchdowns: list[tuple[np.ndarray, str, float]] = []
        self.ids: dict[str, int] = {}
        self.markers: dict[str, Marker] = {}
        self.sampling = False  #: the plant of this run announced itself: its samples are drawn
        self.samples: dict[str, object] = {}
        self.frames = 0
        self._last_pose_stamp = None
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._create_sampler()  # now, so its readers match during the start-up, not after the plant's ready
        self.create_timer(1.0 / self.params['display_rate'], self.publish_scene, clock=self._steady)

    # -- inputs -----------------------------------------------------------------------------------------------
    def on_ready(self, msg: String) -> None:
        if not self.sampling and (not self.params['run_id'] or msg.data == self.params['run_id']):
            self.sampling = True
            self.health.values['sampling since'] = time.strftime('%H:%M:%S')

    def _create_sampler(self) -> None:
        # a node the executor never spins: its readers keep the newest message, taken at display rate.
        # use_sim_time gives it a /clock reader, as the plant expects of every node on the loop's topics
        self.sampler = Node(f'{self.get_name()}_sampler', context=self.context, namespace=self.get_namespace(),
                            start_parameter_services=False, use_global_arguments=False,
                            parameter_overrides=[Parameter('use_sim_time', value=True)])
        streams = {topics.TRUE_POSE: PoseStamped, topics.COIL_CURRENTS: JointState}
        if self.params['show_measured']:
            streams[topics.MEASURED_POSE] = PoseWithCovarianceStamped
        # the streams' sampled copies (topics.sampled): the publisher sends a few tens a second, not one per period
        self.readers = {t: self.sampler.create_subscription(cls, topics.relative(topics.sampled(t)), _ignore,
                                                            qos.SAMPLE) for t, cls in streams.items()}

    def on_events(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name != 'touchdown':
                continue
            values = {kv.key: kv.value for kv in status.values}
            try:
                position = np.array([float(values[k]) for k in 'xyz'])
                t = float(values['t'])
            except (KeyError, ValueError):
                self.reject('touchdown events rejected', f'{topics.PLANT_EVENTS}: touchdown without t, x, y, z')
                continue
            self.touchdowns.append((position, values.get('surface', status.message), t))

    def on_reset(self) -> None:
        """A new epoch: the touchdowns were of the run before; the pose of t = 0 is drawn again."""
        self.touchdowns.clear()
        self._last_pose_stamp = None

    def on_limit(self, msg: Float64) -> None:
        if np.isfinite(msg.data) and msg.data > 0:
            self.builder.current_limit = float(msg.data)

    def _newest(self, topic: str):
        """The newest message on a sampled topic since the last call (None if none)."""
        sub = self.readers.get(topic)
        newest = None
        while sub is not None:
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
            if taken is None:
                break
            newest = taken[0]
        if newest is not None:
            self.samples[topic] = newest
        return self.samples.get(topic)

    # -- output -----------------------------------------------------------------------------------------------
    def publish_scene(self) -> None:
        if not self.sampling:
            return
        pose = self._newest(topics.TRUE_POSE)
        if pose is None:
            return
        measured = self._newest(topics.MEASURED_POSE)
        currents = self._newest(topics.COIL_CURRENTS)
        stamp = pose.header.stamp
        if self._last_pose_stamp == (stamp.sec, stamp.nanosec) and self.frames:
            return  # nothing moved (paused, or the run ended): the last scene stands (transient local)
        self._last_pose_stamp = (stamp.sec, stamp.nanosec)
        shapes = self.builder.frame(_pose7(pose.pose), None if measured is None else _pose7(measured.pose.pose),
                                    self._rig_currents(currents), self.touchdowns)
        cache = self.markers
        for s in shapes:
            cache[s.name] = to_marker(s, self.ids.setdefault(s.name, len(self.ids)), stamp, marker=cache.get(s.name))
        self.scene_pub.publish(MarkerArray(markers=[cache[s.name] for s in shapes]))
        self.frames += 1

    def _rig_currents(self, msg: JointState | None) -> list[float] | None:
        """The currents of ``msg`` in the rig's coil order; None (coils drawn uncoloured) if there are none or they
        are not the rig's coils (counted)."""
        if msg is None:
            return None
        try:
            return cv.currents_list(msg, topics.COIL_CURRENTS, self.coils)
        except InputError:
            self.health.count('currents not of this rig')
            return None

    def update_health(self) -> None:
        self.health.values['frames'] = str(self.frames)
        self.health.values['touchdowns'] = str(len(self.touchdowns))
        self.finish_health('publishing the scene' if self.sampling else 'waiting for the plant')

    def destroy_node(self) -> None:
        if self.sampler is not None:
            self.sampler.destroy_node()
        super().destroy_node()


def _ignore(_msg) -> None:
    """The sampling readers' callback: never called (their node is not spun)."""


def _pose7(pose) -> tuple[float, ...]:
    p, o = pose.position, pose.orientation
    return (p.x, p.y, p.z, o.x, o.y, o.z, o.w)


def main(args=None) -> int:
    return run_node(SceneNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
