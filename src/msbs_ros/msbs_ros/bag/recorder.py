"""The recorder behind ``msbs bag record``: ``ros2 bag record`` (Jazzy) without rosbag2.

Raw subscriptions on a node no executor spins are drained every ``DRAIN_PERIOD`` by ``take`` with the message
info (~3 us per message; an executor callback costs ~40 us). As rosbag2's recorder (``recorder.cpp``): MCAP log
time = rmw received timestamp (with ``--use-sim-time``: the ``/clock`` time at receipt), publish time = DDS
source timestamp; with ``--use-sim-time`` nothing is written before the first ``/clock`` (what arrives earlier is
held and written with the first ``/clock`` time). Topics are discovered by polling the graph. A flush every
``FLUSH_PERIOD`` bounds what a SIGKILL loses (< 0.5 s); SIGINT/SIGTERM close the bag; a full disk ends the
recording with one line and leaves what was flushed for ``msbs bag reindex``. Services (std_srvs/srv/Trigger):
``~/pause``, ``~/resume``, ``~/is_paused`` (success = paused), ``~/split_bagfile``.
"""
from __future__ import annotations

import bisect
import errno
import re
import signal
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

from msbs_ros import transport
from msbs_ros.bag.errors import BagError
from msbs_ros.bag.info import SERVICE_EVENT_SUFFIX, is_service_event
from msbs_ros.bag.offered_qos import qos_from_rclpy, subscription_qos
from msbs_ros.bag.storage import BagWriter
from msbs_ros.topics import message_class

__all__ = ['FLUSH_PERIOD', 'RecordOptions', 'TopicFilter', 'default_output', 'record']

#: seconds between flushes: a SIGKILL loses at most this plus one drain period (0.47 s)
FLUSH_PERIOD = 0.45
#: seconds between drains of the subscriptions' queues (each holds >= 1000 messages, 1 s at 1 kHz): fewer
#: wake-ups of a process that competes with the graph for 2 cores
DRAIN_PERIOD = 0.02
#: messages held while waiting for the first /clock (--use-sim-time); beyond, the oldest are dropped
PRE_CLOCK_LIMIT = 100_000


def default_output(now: datetime | None = None) -> Path:
    """``bags/rosbag2_YYYY_MM_DD-HH_MM_SS`` relative to the current directory, as ``ros2 bag record``."""
    return Path('bags') / (now or datetime.now()).strftime('rosbag2_%Y_%m_%d-%H_%M_%S')


@dataclass
class TopicFilter:
    """Which topics to record, as Jazzy's ``ros2 bag record``: ``all_topics`` or the names in ``topics`` or those
    matching ``regex``; service event topics (``<service>/_service_event``) with ``all_services``, ``services``
    or ``regex``; minus ``exclude_regex``. Hidden topics (a name part starting with ``_``) only with
    ``include_hidden`` or by name."""

    all_topics: bool = False
    topics: Sequence[str] = ()
    regex: str | None = None
    exclude_regex: str | None = None
    include_hidden: bool = False
    all_services: bool = False
    services: Sequence[str] = ()

    def __post_init__(self) -> None:
        def absolute(names: Sequence[str]) -> set[str]:
            return {t if t.startswith('/') else f'/{t}' for t in names}

        self._names = absolute(self.topics)
        self._services = absolute(self.services)
        try:
            self._re = re.compile(self.regex) if self.regex else None
            self._ex = re.compile(self.exclude_regex) if self.exclude_regex else None
        except re.error as exc:
            raise BagError('--regex/--exclude-regex', f'bad regular expression: {exc}') from None
        if not (self.all_topics or self._names or self._re or self.all_services or self._services):
            raise BagError('msbs bag record', 'nothing to record; give --all, --all-topics, --all-services, '
                                              '--topics NAME..., --services NAME... or --regex REGEX')

    def __call__(self, name: str, msgtype: str = '') -> bool:
        if self._ex is not None and self._ex.search(name):
            return False
        if is_service_event(name, msgtype):
            service = name[:-len(SERVICE_EVENT_SUFFIX)]
            return (self.all_services or service in self._services
                    or bool(self._re is not None and self._re.search(name)))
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
    compression: str = 'none'  #: MCAP chunk compression: none, zstd, lz4
    chunk_size: int = 768 * 1024  #: MCAP chunk size, bytes
    start_paused: bool = False
    custom_data: dict[str, str] = field(default_factory=dict)


@dataclass
class _Sub:
    name: str
    handle: int
    subscription: object
    msg_type: type


class _SimClock:
    """ROS time from the recorded ``/clock`` messages: the clock value in force at a given receive time."""

    def __init__(self) -> None:
        self.recv: list[int] = []
        self.value: list[int] = []

    @property
    def started(self) -> bool:
        return bool(self.recv)

    def add(self, received_ns: int, clock_ns: int) -> None:
        i = bisect.bisect_right(self.recv, received_ns)  # two subscriptions feed it: keep receive order
        self.recv.insert(i, received_ns)
        self.value.insert(i, clock_ns)
        if len(self.recv) > 4096:  # keep the recent past only
            del self.recv[:2048], self.value[:2048]

    def at(self, received_ns: int) -> int:
        i = bisect.bisect_right(self.recv, received_ns) - 1
        return self.value[max(i, 0)]


def _clock_ns(data: bytes) -> int:
    """Time in a CDR ``rosgraph_msgs/msg/Clock`` (4-byte encapsulation header, int32 sec, uint32 nanosec)."""
    sec = int.from_bytes(data[4:8], 'little' if data[1] == 1 else 'big', signed=True)
    nsec = int.from_bytes(data[8:12], 'little' if data[1] == 1 else 'big')
    return sec * 1_000_000_000 + nsec


def _take_all(sub, msg_type: type) -> list[tuple[bytes, dict]]:
    """Every message waiting in a raw subscription's queue, with its message info."""
    # Subscription.handle.take_message is what rclpy's own executors call (rclpy/executors.py, Jazzy); the
    # EventsExecutor cannot hand over the message info (SystemError in these wheels) and a callback costs
    # an order of magnitude more per message than this take (python test/bench/bench_bag.py)
    out = []
    handle = sub.handle
    with handle:
        while (taken := handle.take_message(msg_type, True)) is not None:
            out.append(taken)
    return out


class _Definitions:
    """A topic's message definition and type hash for the bag: rosbags' Jazzy typestore (loaded on first use); a
    type it does not know keeps its bytes and the hash its publisher announces."""

    def __init__(self) -> None:
        self._store = None

    def __call__(self, msgtype: str, infos: list) -> tuple[str, str]:
        if self._store is None:
            from rosbags.typesys import Stores, get_typestore
            self._store = get_typestore(Stores.ROS2_JAZZY)
        if msgtype in self._store.types:
            return self._store.generate_msgdef(msgtype, ros_version=2)[0], self._store.hash_rihs01(msgtype)
        return '', next((str(i.topic_type_hash) for i in infos if i.topic_type == msgtype), '')


class _Intake:
    """What the recorder takes from its raw subscriptions into the writer: log times from the receive time (with
    ``--use-sim-time``, the /clock time at receipt; what arrives before the first /clock is held), nothing while
    paused."""

    def __init__(self, writer: BagWriter, sim: _SimClock | None, clock_sub, paused: bool) -> None:
        self.writer, self.sim, self.clock_sub = writer, sim, clock_sub
        self.paused = paused
        self.subs: list[_Sub] = []
        self.held: list[tuple[int, int, bytes, int]] = []  #: (handle, received ns, data, source ns) before /clock
        #: a frame source's handle -> (its topic, the handle of the /tf it feeds): msbs_ros.frames
        self.frames: dict[int, tuple[str, int]] = {}

    def emit(self, handle: int, log_time: int, data: bytes, source: int) -> None:
        """Write one message and, from a frame source, the /tf message derived from it (same times)."""
        self.writer.write(handle, log_time, data, source)
        derived = self.frames.get(handle)
        if derived is not None:
            from msbs_ros.frames import tf_from_pose

            self.writer.write(derived[1], log_time, tf_from_pose(derived[0], data), source)

    def write(self, handle: int, received: int, data: bytes, source: int) -> None:
        sim = self.sim
        if sim is None:
            self.emit(handle, received, data, source)
        elif sim.started:
            self.emit(handle, sim.at(received), data, source)
        else:
            self.held.append((handle, received, data, source))
            if len(self.held) > PRE_CLOCK_LIMIT:
                del self.held[:len(self.held) - PRE_CLOCK_LIMIT]

    def drain(self) -> None:
        batches = [(s, _take_all(s.subscription, s.msg_type)) for s in self.subs]
        sim = self.sim
        if self.clock_sub is not None:  # after the others: every message taken has its /clock in the history
            clocks = _take_all(self.clock_sub, self.clock_sub.msg_type)
            clocks += [c for s, batch in batches if s.name == '/clock' for c in batch]  # a recorded /clock too
            first = not sim.started
            for data, info in clocks:
                sim.add(info['received_timestamp'], _clock_ns(data))
            if first and sim.started and self.held:
                for handle, received, d, source in self.held:
                    self.emit(handle, sim.at(received), d, source)
                self.held.clear()
        if self.paused:
            return  # taken and dropped, as rosbag2 drops what arrives while paused
        for s, batch in batches:
            for data, info in batch:
                self.write(s.handle, info['received_timestamp'], data, info['source_timestamp'])


def _services(node, intake: _Intake, writer: BagWriter, say: Callable[[str], None]) -> None:
    """rosbag2's recorder services (std_srvs Trigger): ~/pause, ~/resume, ~/split_bagfile, ~/is_paused."""
    from std_srvs.srv import Trigger

    def service(name: str, action: Callable[[], str]) -> None:
        def handler(_request, response):
            response.message = action()
            response.success = True
            return response
        node.create_service(Trigger, f'~/{name}', handler)

    def set_paused(value: bool) -> str:
        intake.drain()  # what arrived before the call is written (pause) or dropped (resume), never misfiled
        intake.paused = value
        say('Pausing recording.' if value else 'Resuming recording.')
        return 'paused' if value else 'recording'

    def split() -> str:
        intake.drain()  # what arrived before the call goes to the file being closed
        writer.split()
        say(f'Split: now writing {writer.current_file}')
        return str(writer.current_file)

    def is_paused(_request, response):
        response.success, response.message = intake.paused, 'paused' if intake.paused else 'recording'
        return response

    service('pause', lambda: set_paused(True))
    service('resume', lambda: set_paused(False))
    service('split_bagfile', split)
    node.create_service(Trigger, '~/is_paused', is_paused)


class _Recording:
    """One recording: its two nodes (``node`` spun for discovery and the services, ``io_node`` holding the raw
    subscriptions whose queues are drained by take, :class:`_Intake`), the writer and the topics seen."""

    def __init__(self, opts: RecordOptions, writer: BagWriter, say: Callable[[str], None]) -> None:
        import rclpy
        from rclpy.experimental import EventsExecutor

        self.opts, self.writer, self.say = opts, writer, say
        self.node = rclpy.create_node(opts.node_name, start_parameter_services=False)
        self.io_node = rclpy.create_node(f'{opts.node_name}_io', start_parameter_services=False)
        self.executor = EventsExecutor()
        self.executor.add_node(self.node)
        self.subscribed: set[str] = set()
        self.skipped: set[str] = set()
        sim = _SimClock() if opts.use_sim_time else None
        clock_sub = None
        if sim is not None:
            from rclpy.qos import QoSProfile, ReliabilityPolicy
            from rosgraph_msgs.msg import Clock
            clock_sub = self.io_node.create_subscription(
                Clock, '/clock', lambda _m: None, QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT),
                raw=True)
        self.intake = _Intake(writer, sim, clock_sub, opts.start_paused)
        self.tf_handles: dict[str, int] = {}  #: the /tf channels this recorder writes itself
        self.definition = _Definitions()
        _services(self.node, self.intake, writer, say)

    def subscribe(self, name: str, msgtype: str) -> None:
        try:
            cls = message_class(msgtype)
        except LookupError as exc:
            if name not in self.skipped:
                self.say(f"not recording '{name}': {exc}")
                self.skipped.add(name)
            return
        infos = self.node.get_publishers_info_by_topic(name)
        offered = [qos_from_rclpy(i.qos_profile) for i in infos if i.topic_type == msgtype]
        msgdef, type_hash = self.definition(msgtype, infos)
        handle = self.writer.add_topic(name, msgtype, msgdef, type_hash, offered)
        sub = self.io_node.create_subscription(cls, name, lambda _m: None, subscription_qos(offered), raw=True)
        self.intake.subs.append(_Sub(name, handle, sub, cls))
        self.subscribed.add(name)
        self.say(f"Subscribed to topic '{name}'")
        self._derive_frames(name)

    def _derive_frames(self, name: str) -> None:
        """A sampled pose the filter lets /tf be derived from (msbs_ros.frames): its /tf channel, once; not when
        the graph has a /tf publisher of its own (that one is recorded instead)."""
        from msbs_ros import frames

        tf = frames.tf_topic(name)
        if (tf is None or not self.opts.topic_filter(tf, frames.TF_TYPE) or tf in self.subscribed
                or self.node.get_publishers_info_by_topic(tf)):
            return
        handle = self.tf_handles.get(tf)
        if handle is None:
            msgdef, type_hash = frames.definition()
            handle = self.tf_handles[tf] = self.writer.add_topic(tf, frames.TF_TYPE, msgdef, type_hash)
            self.say(f"Writing '{tf}' from the sampled poses (no tf2_msgs here: msbs_ros.frames)")
        self.intake.frames[self.intake.subs[-1].handle] = (name, handle)

    def discover(self) -> None:
        for name, types in self.node.get_topic_names_and_types():
            if (name in self.subscribed or name in self.skipped or name in self.tf_handles
                    or not self.opts.topic_filter(name, types[0])):
                continue
            if not self.node.get_publishers_info_by_topic(name):
                continue  # only subscribers so far: no QoS to adapt to, wait for a publisher
            self.subscribe(name, types[0])

    def run(self, stopped: Callable[[], bool]) -> None:
        """Take, write and flush until ``stopped()``; discover new topics every ``polling_interval``."""
        import rclpy

        opts, writer, intake = self.opts, self.writer, self.intake
        self.discover()
        extra = f', {opts.compression} chunks' if opts.compression != 'none' else ''
        self.say(f"Recording to '{opts.output}' ({opts.storage}{extra})" + (' paused' if intake.paused else ''))
        last_flush = last_poll = time.monotonic()
        while not stopped() and rclpy.ok():
            self.executor.spin_once(timeout_sec=DRAIN_PERIOD)
            intake.drain()
            t = time.monotonic()
            if t - last_flush >= FLUSH_PERIOD:
                writer.flush()
                last_flush = t
            if not opts.no_discovery and t - last_poll >= opts.polling_interval:
                self.discover()
                last_poll = t
        intake.drain()  # what arrived before the signal
        if intake.held:
            self.say(f'{len(intake.held)} messages arrived but no /clock did: not written (--use-sim-time)')

    def destroy(self) -> None:
        self.executor.shutdown(timeout_sec=0.5)
        self.io_node.destroy_node()
        self.node.destroy_node()


def record(opts: RecordOptions, *, log: Callable[[str], None] | None = None) -> int:
    """Record until SIGINT or SIGTERM; returns 0 (1 if the disk filled). BagError if the output exists."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    def say(text: str) -> None:
        (log or (lambda t: print(f'[msbs bag record] {t}', file=sys.stderr, flush=True)))(text)

    if opts.output.exists():
        raise BagError(opts.output, 'exists already, not overwriting')
    writer = BagWriter(opts.output, opts.storage, int(opts.max_bag_duration * 1e9), int(opts.max_bag_size),
                       dict(opts.custom_data), opts.compression, opts.chunk_size)
    stop = {'flag': False}
    old = {s: signal.signal(s, lambda *_: stop.update(flag=True)) for s in (signal.SIGINT, signal.SIGTERM)}
    transport.configure()
    rclpy.init(args=['--ros-args', *opts.ros_args] if opts.ros_args else None,
               signal_handler_options=SignalHandlerOptions.NO)
    recording = None
    try:
        recording = _Recording(opts, writer, say)
        try:
            writer.open()
        except OSError as exc:
            raise BagError(opts.output, f'cannot create: {exc.strerror}') from None
        try:
            recording.run(lambda: stop['flag'])
            writer.close()
            say(f'Recorded {writer.message_count} messages; bag closed: {opts.output}')
        except OSError as exc:
            writer.abandon()
            what = 'disk full' if exc.errno in (errno.ENOSPC, errno.EDQUOT) else (exc.strerror or str(exc))
            print(f'msbs bag record: {writer.current_file}: {what}; recording stopped after {writer.message_count} '
                  f'messages; the bag holds what was flushed before: run `msbs bag reindex` on it (with space)',
                  file=sys.stderr, flush=True)
            return 1
    finally:
        if recording is not None:
            recording.destroy()
        rclpy.try_shutdown()
        for s, handler in old.items():
            signal.signal(s, handler)
    return 0


