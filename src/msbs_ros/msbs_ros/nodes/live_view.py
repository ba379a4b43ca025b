"""live_view node: the graph's topics on a Foxglove WebSocket server (``foxglove-sdk``), while the run goes on.

The messages go out as they are on the wire (CDR, ``ros2msg`` schemas from the Jazzy type store), so Foxglove
decodes them as it decodes a bag.  The per-period streams (pose, measured pose, currents, wrench estimate) are
sampled at ``display_rate`` by readers that keep only the newest message (best effort, depth 1, on a node the
executor does not spin), so the loop is not slowed by the viewer; the scene, setpoints, events and diagnostics are
forwarded as they come.  The frames (``/tf``, :mod:`msbs_ros.frames`) go out with every sampled pose, so the 3D
panel follows the model (the graph itself has no /tf: no ``tf2_msgs`` here).  The server binds 127.0.0.1 unless
``allow_remote`` (``msbs launch --foxglove-host``).
"""
from __future__ import annotations

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter

from msbs_ros import frames, qos, topics
from msbs_ros.addresses import check_host
from msbs_ros.nodes.base import GraphNode
from msbs_ros.nodes.spin import run_node
from msbs_ros.params import ParamSpec

#: sampled at display rate: per-period streams
SAMPLED = (topics.TRUE_POSE, topics.MEASURED_POSE, topics.COIL_CURRENTS, topics.WRENCH_ESTIMATE)
#: forwarded as they come (topic -> QoS profile name)
FORWARDED = {topics.SCENE: 'scene', topics.SETPOINT: 'commands', topics.PLANT_EVENTS: 'events',
             topics.DIAGNOSTICS: 'diagnostics', topics.PLANT_PAUSED: 'events'}


def specs() -> tuple[ParamSpec, ...]:
    return (
        ParamSpec('port', 8765, 'Foxglove WebSocket port (0: any free port, logged)', '', bounds=(0, 65535)),
        ParamSpec('host', '127.0.0.1', 'address to bind the WebSocket server to'),
        ParamSpec('allow_remote', False, 'allow a non-loopback host (anyone who reaches it sees the run)'),
        ParamSpec('display_rate', 30.0, 'rate of the sampled streams (wall clock)', 'Hz', bounds=(0.1, 1000.0)),
    )


def ros2msg_schema(msgtype: str):
    """The ``ros2msg`` schema of a ROS type (``pkg/msg/Name``), as Foxglove and MCAP expect it."""
    import foxglove
    from rosbags.typesys import Stores, get_typestore

    text, _ = get_typestore(Stores.ROS2_JAZZY).generate_msgdef(msgtype, ros_version=2)
    return foxglove.Schema(name=msgtype, encoding='ros2msg', data=text.encode())


class LiveViewNode(GraphNode):
    def __init__(self, **kwargs) -> None:
        import foxglove

        super().__init__('live_view', specs(), **kwargs)
        p = self.params
        check_host(p['host'], p['allow_remote'])
        self.fox = foxglove.Context()
        self.server = foxglove.start_server(name='msbs', host=p['host'], port=p['port'], context=self.fox)
        self.get_logger().info(f'Foxglove live view on ws://{p["host"]}:{self.server.port} '
                               '(Foxglove: Open connection -> Foxglove WebSocket)')
        self.health.values['url'] = f'ws://{p["host"]}:{self.server.port}'
        self.channels: dict[str, object] = {}
        self.forwarded = 0
        for topic, profile in FORWARDED.items():
            self.create_subscription(_msg_class(topic), topic, lambda raw, t=topic: self._send(t, raw),
                                     qos.profile(profile, self.mode), raw=True)
        # a node the executor never spins: its readers keep the newest message (see nodes/scene.py)
        self.sampler = Node('live_view_sampler', context=self.context, namespace=self.get_namespace(),
                            start_parameter_services=False, use_global_arguments=False,
                            parameter_overrides=[Parameter('use_sim_time', value=True)])
        # the streams' sampled copies (topics.sampled), shown under their own names, as in a --record bag
        self.readers = {t: self.sampler.create_subscription(_msg_class(t), topics.relative(topics.sampled(t)),
                                                            _ignore, qos.SAMPLE, raw=True) for t in SAMPLED}
        self._channel(frames.TF)  # advertised from the start: a viewer subscribes before the first frame comes
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0 / p['display_rate'], self.sample, clock=self._steady)

    def _channel(self, topic: str):
        ch = self.channels.get(topic)
        if ch is None:
            import foxglove

            if topic == frames.TF:  # in the graph's namespace, as the recorder writes it: <namespace>/tf
                name, msgtype = self.resolve_topic_name(frames.TF.lstrip('/')), frames.TF_TYPE
            else:
                name, msgtype = self.resolved(topic), topics.TOPIC_BY_NAME[topic].type
            ch = foxglove.Channel(name, schema=ros2msg_schema(msgtype), message_encoding='cdr', context=self.fox)
            self.channels[topic] = ch
        return ch

    def _send(self, topic: str, raw: bytes) -> None:
        self._channel(topic).log(bytes(raw), log_time=self.now_ns())
        self.forwarded += 1

    def sample(self) -> None:
        for topic, sub in self.readers.items():
            newest = None
            while True:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, True)
                if taken is None:
                    break
                newest = taken[0]
            if newest is not None:
                name = topics.sampled(topic)
                self._send(name, newest)  # under the sample's name, as bags record it
                if name in frames.SOURCES:
                    self._send(frames.TF, frames.tf_from_pose(name, newest))

    def update_health(self) -> None:
        self.health.values['messages sent'] = str(self.forwarded)
        self.finish_health('serving the live view')

    def destroy_node(self) -> None:
        try:
            self.server.stop()
        finally:
            self.sampler.destroy_node()
            super().destroy_node()


def _msg_class(topic: str):
    import importlib

    pkg, _, name = topics.TOPIC_BY_NAME[topic].type.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


def _ignore(_msg) -> None:
    """The sampling readers' callback: never called (their node is not spun)."""


def main(args=None) -> int:
    return run_node(LiveViewNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
