"""The recorder node behind ``msbs bag record``: ``ros2 bag record`` without rosbag2.

Raw subscriptions hand over the serialized CDR exactly as received; each message is appended with its receive
time (ROS time: ``/clock`` with ``--use-sim-time``). Topics are discovered by polling the graph, so topics that
appear after the start are recorded too. Every ``FLUSH_PERIOD`` the storage is flushed (MCAP chunk closed and
written / sqlite3 committed), so a SIGKILL loses at most that much; SIGINT and SIGTERM close the bag cleanly.
"""
from __future__ import annotations

import re
import signal
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

from msbs_ros.bag.errors import BagError
from msbs_ros.bag.offered_qos import message_class, qos_from_rclpy, subscription_qos
from msbs_ros.bag.storage import BagWriter

__all__ = ['FLUSH_PERIOD', 'RecordOptions', 'TopicFilter', 'default_output', 'record']

#: seconds between flushes: a SIGKILL loses at most this much (the issue allows one second)
FLUSH_PERIOD = 0.5


def default_output(now: datetime | None = None) -> Path:
    """``bags/rosbag2_YYYY_MM_DD-HH_MM_SS`` relative to the current directory, as ``ros2 bag record``."""
    return Path('bags') / (now or datetime.now()).strftime('rosbag2_%Y_%m_%d-%H_%M_%S')


@dataclass
class TopicFilter:
    """Which topics to record: ``all_topics`` or the names in ``topics`` or those matching ``regex``, minus
    ``exclude_regex``; hidden topics (a name part starting with ``_``) only with ``include_hidden``."""

    all_topics: bool = False
    topics: Sequence[str] = ()
    regex: str | None = None
    exclude_regex: str | None = None
    include_hidden: bool = False

    def __post_init__(self) -> None:
        self._names = {t if t.startswith('/') else f'/{t}' for t in self.topics}
        try:
            self._re = re.compile(self.regex) if self.regex else None
            self._ex = re.compile(self.exclude_regex) if self.exclude_regex else None
        except re.error as exc:
            raise BagError('--regex/--exclude-regex', f'bad regular expression: {exc}') from None
        if not (self.all_topics or self._names or self._re):
            raise BagError('msbs bag record', 'nothing to record; give --all, --topics NAME... or --regex REGEX')

    def __call__(self, name: str) -> bool:
        if self._ex is not None and self._ex.search(name):
            return False
        if name in self._names:
            return True  # named explicitly: hidden or not
        if not self.include_hidden and any(part.startswith('_') for part in name.split('/')):
            return False
        return self.all_topics or bool(self._re is not None and self._re.search(name))


@dataclass
class RecordOptions:
    """Everything ``msbs bag record`` takes (see ``msbs bag record --help``)."""

    output: Path
    topic_filter: TopicFilter
    storage: str = 'mcap'
    max_bag_duration: float = 0.0  #: s, 0: no split
    max_bag_size: int = 0  #: bytes, 0: no split
    use_sim_time: bool = False
    polling_interval: float = 0.1  #: s between graph polls
    no_discovery: bool = False
    node_name: str = 'msbs_bag_recorder'
    ros_args: Sequence[str] = field(default_factory=list)


def record(opts: RecordOptions, *, log: Callable[[str], None] | None = None) -> int:
    """Record until SIGINT or SIGTERM; returns 0. Raises :class:`BagError` if the output exists."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions
    from rosbags.typesys import Stores, get_typestore

    def say(text: str) -> None:
        (log or (lambda t: print(f'[msbs bag record] {t}', file=sys.stderr, flush=True)))(text)

    if opts.output.exists():
        raise BagError(opts.output, 'exists already, not overwriting')
    typestore = get_typestore(Stores.ROS2_JAZZY)
    writer = BagWriter(opts.output, opts.storage, int(opts.max_bag_duration * 1e9), int(opts.max_bag_size))

    stop = {'flag': False}

    def on_signal(signum: int, _frame: object) -> None:
        stop['flag'] = True

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    rclpy.init(args=['--ros-args', *opts.ros_args] if opts.ros_args else None,
               signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(opts.node_name, parameter_overrides=[Parameter('use_sim_time', value=opts.use_sim_time)],
                             start_parameter_services=False)
    executor = EventsExecutor()
    executor.add_node(node)
    clock = node.get_clock()
    now_ns: Callable[[], int] = (lambda: clock.now().nanoseconds) if opts.use_sim_time else time.time_ns
    subscriptions: dict[str, object] = {}
    skipped: set[str] = set()

    def subscribe(name: str, msgtype: str) -> None:
        try:
            cls = message_class(msgtype)
        except LookupError as exc:
            if name not in skipped:
                say(f"not recording '{name}': {exc}")
                skipped.add(name)
            return
        infos = node.get_publishers_info_by_topic(name)
        offered = [qos_from_rclpy(i.qos_profile) for i in infos if i.topic_type == msgtype]
        if msgtype in typestore.types:
            msgdef, _ = typestore.generate_msgdef(msgtype, ros_version=2)
            type_hash = typestore.hash_rihs01(msgtype)
        else:  # a type rosbags does not know: keep the bytes and the hash the publisher announces
            msgdef = ''
            type_hash = next((str(i.topic_type_hash) for i in infos if i.topic_type == msgtype), '')
        handle = writer.add_topic(name, msgtype, msgdef, type_hash, offered)

        def on_message(data: bytes, handle: int = handle) -> None:
            writer.write(handle, now_ns(), data)

        subscriptions[name] = node.create_subscription(cls, name, on_message, subscription_qos(offered), raw=True)
        say(f"Subscribed to topic '{name}'")

    def discover() -> None:
        for name, types in node.get_topic_names_and_types():
            if name in subscriptions or name in skipped or not opts.topic_filter(name):
                continue
            if not node.get_publishers_info_by_topic(name):
                continue  # only subscribers so far: no QoS to adapt to, wait for a publisher
            subscribe(name, types[0])

    writer.open()
    say(f"Recording to '{opts.output}' ({opts.storage})")
    try:
        discover()
        last_flush = last_poll = time.monotonic()
        while not stop['flag'] and rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
            t = time.monotonic()
            if t - last_flush >= FLUSH_PERIOD:
                writer.flush()
                last_flush = t
            if not opts.no_discovery and t - last_poll >= opts.polling_interval:
                discover()
                last_poll = t
    finally:
        writer.close()
        say(f'Recorded {writer.message_count} messages; bag closed: {opts.output}')
        executor.shutdown(timeout_sec=0.5)
        node.destroy_node()
        rclpy.try_shutdown()
        for s, handler in old.items():
            signal.signal(s, handler)
    return 0
