"""``msbs bag play``: republish a bag's serialized messages with their original timing (like ``ros2 bag play``).

The bag is checked first (metadata, storage files and their damage, message types; :mod:`msbs_ros.bag.info`) and
read as a stream (:mod:`msbs_ros.bag.reader`). Each topic gets a publisher with the QoS its publishers offered at
record time when they all offered the same (keep last 10), or rosbag2's default profile with a warning when they
differed (``rosbag2_storage/qos.cpp``, adapt_offer_to_recorded_offers). Messages go out as the recorded bytes.
As rosbag2 Jazzy: ``--clock`` publishes ``/clock`` from the bag time and the recorded ``/clock`` is then not
republished; ``--delay`` sleeps before every loop; ``--start-paused``; services (see :mod:`msbs_ros.bag.control`)
``~/pause``, ``~/resume``, ``~/is_paused``, ``~/play_next`` and the ``rate`` parameter (set while playing).
"""
from __future__ import annotations

import signal
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from msbs_ros import transport
from msbs_ros.bag.errors import BagError
from msbs_ros.bag.info import read_bag_info
from msbs_ros.bag.offered_qos import play_qos
from msbs_ros.topics import message_class

__all__ = ['PlayOptions', 'play']

CLOCK_TOPIC = '/clock'


@dataclass
class PlayOptions:
    """``msbs bag play`` arguments: speed factor, topic subset, loop, /clock rate (Hz, None: no /clock),
    start offset into the bag (s), a sleep before every loop (s), start paused, node name."""

    path: Path
    rate: float = 1.0
    topics: Sequence[str] = ()
    loop: bool = False
    clock_hz: float | None = None
    start_offset: float = 0.0
    delay: float = 0.0
    start_paused: bool = False
    node_name: str = 'msbs_bag_player'
    allow_damaged: bool = False


class _BagClock:
    """Bag time as a function of wall time: runs at ``rate``, stops while paused, jumps on play-next."""

    def __init__(self, start: int, rate: float, paused: bool) -> None:
        self.rate, self.paused = rate, paused
        self.held = False  #: during --delay: time stands at the start
        self._bag, self._wall = start, time.monotonic()

    def now(self, wall: float | None = None) -> int:
        if self.paused or self.held:
            return self._bag
        return self._bag + int(((time.monotonic() if wall is None else wall) - self._wall) * self.rate * 1e9)

    def wall_of(self, bag_ns: int) -> float:
        return self._wall + (bag_ns - self._bag) / 1e9 / self.rate

    def _anchor(self) -> None:
        self._bag, self._wall = self.now(), time.monotonic()

    def set_paused(self, paused: bool) -> None:
        self._anchor()
        self.paused = paused

    def set_rate(self, rate: float) -> None:
        self._anchor()
        self.rate = rate

    def jump(self, bag_ns: int) -> None:
        self._bag, self._wall = bag_ns, time.monotonic()


def _playable_topics(info, opts: PlayOptions, warn=lambda _text: None) -> dict[str, tuple[type, Any]]:
    """{topic: (message class, the bag's topic record)} of what ``opts`` plays; BagError naming a topic asked for
    that the bag lacks or cannot be published (type not installed); such a topic not asked for by name (the
    recorder's /tf: no tf2_msgs here, msbs_ros.frames) is left out with one ``warn`` line."""
    bag = info.path
    wanted = {t if t.startswith('/') else f'/{t}' for t in opts.topics}
    missing = wanted - {t.name for t in info.topics}
    if missing:
        raise BagError(bag, f'no topic {", ".join(sorted(missing))} in this bag')
    topics = {}
    for t in info.topics:
        if (wanted and t.name not in wanted) or (opts.clock_hz and t.name == CLOCK_TOPIC):
            continue  # with --clock the player is the time source: the recorded /clock is not replayed
        try:
            topics[t.name] = (message_class(t.type), t)
        except LookupError as exc:
            if not wanted:
                warn(f'not playing {t.name}: {exc}')
                continue
            raise BagError(bag / 'metadata.yaml' if bag.is_dir() else bag, f'topic {t.name}: cannot publish: {exc}') \
                from None
    return topics


def _controls(node, clock: _BagClock, opts: PlayOptions) -> dict[str, bool]:
    """rosbag2's player controls on ``node``: the ``rate`` parameter and the Trigger services ~/pause, ~/resume,
    ~/toggle_paused, ~/is_paused, ~/play_next; returns the step request ``{'next': bool}`` play_next sets."""
    from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
    from std_srvs.srv import Trigger

    step = {'next': False}

    def on_params(params) -> SetParametersResult:
        for p in params:
            if p.name == 'rate':
                value = float(p.value)
                if not 0 < value < float('inf'):
                    return SetParametersResult(successful=False, reason='rate must be a finite number > 0')
                clock.set_rate(value)
        return SetParametersResult(successful=True)

    node.declare_parameter('rate', float(opts.rate), ParameterDescriptor(
        description='playback speed factor', floating_point_range=[FloatingPointRange(
            from_value=1e-6, to_value=1e6)]))
    node.add_on_set_parameters_callback(on_params)

    def trigger(name: str, action) -> None:
        def handler(_request, response):
            response.success, response.message = action()
            return response
        node.create_service(Trigger, f'~/{name}', handler)

    def set_paused(value: bool) -> tuple[bool, str]:
        clock.set_paused(value)
        return True, 'paused' if value else 'playing'

    def play_next() -> tuple[bool, str]:
        if not clock.paused:
            return False, 'not paused'
        step['next'] = True
        return True, 'publishing the next message'

    trigger('pause', lambda: set_paused(True))
    trigger('resume', lambda: set_paused(False))
    trigger('toggle_paused', lambda: set_paused(not clock.paused))
    trigger('is_paused', lambda: (clock.paused, 'paused' if clock.paused else 'playing'))
    trigger('play_next', play_next)
    return step


class _ClockOut:
    """``--clock HZ``: the player's /clock at HZ of wall clock (the bag's time by :class:`_BagClock`), published
    while it waits; ``poll`` is the longest wait between two looks."""

    def __init__(self, node, clock: _BagClock, executor, clock_hz: float) -> None:
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock

        self.clock, self.executor, self._msg_type = clock, executor, Clock
        self.pub = node.create_publisher(Clock, CLOCK_TOPIC, QoSProfile(
            depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)) if clock_hz else None
        self.period = 1.0 / clock_hz if clock_hz else None
        self.poll = min(0.01, self.period or 0.01)
        self._next = 0.0

    def tick(self) -> None:
        wall = time.monotonic()
        if self.pub is not None and wall >= self._next:
            ns = self.clock.now(wall)
            msg = self._msg_type()
            msg.clock.sec, msg.clock.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
            self.pub.publish(msg)
            self._next = wall + self.period

    def wait(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            self.tick()
            self.executor.spin_once(timeout_sec=min(left, self.poll))


def _publishers(node, topics: dict, warn: Callable[[str], None]) -> dict:
    """topic -> publisher, with the QoS its recorded publishers offered (rosbag2's rule, :func:`play_qos`)."""
    pubs = {}
    for name, (cls, t) in topics.items():
        profile, mixed = play_qos(t.offered_qos_profiles)
        if mixed:
            warn(f'not all original publishers on topic {name} offered the same QoS profiles; falling back '
                 'to the default publisher profile (reliable, volatile, keep last 10), as rosbag2 does')
        pubs[name] = node.create_publisher(cls, name, profile)
    return pubs


def _wait_until_due(log_time: int, clock: _BagClock, step: dict, out: _ClockOut, executor) -> None:
    """Spin (serving the controls and /clock) until the message logged at ``log_time`` is due, or a
    play-next asks for it (then the clock jumps to it)."""
    while True:
        if step['next']:
            step['next'] = False
            clock.jump(log_time)
            return
        if not clock.paused and time.monotonic() >= clock.wall_of(log_time):
            return
        out.tick()
        left = clock.wall_of(log_time) - time.monotonic() if not clock.paused else 0.01
        executor.spin_once(timeout_sec=max(0.0, min(left, out.poll)))


def _send(info, names: list[str], opts: PlayOptions, pubs: dict, clock: _BagClock, step: dict, out: _ClockOut,
          executor) -> int:
    """Publish the messages of ``names`` from ``start_offset`` on, each when it is due (once, or over and over
    with ``loop``, each pass after ``delay``); the count sent."""
    from msbs_ros.bag.reader import read_messages

    first = info.start + int(opts.start_offset * 1e9)
    sent = 0
    while True:
        clock.jump(first)
        if opts.delay:
            clock.held = True
            out.wait(opts.delay)  # before every loop, as rosbag2's --delay; /clock stands at the start
            clock.held = False
            clock.jump(first)
        for m in read_messages(info.storage_files, info.storage, names):
            if m.log_time < first:
                continue
            _wait_until_due(m.log_time, clock, step, out, executor)
            out.tick()
            pubs[m.topic].publish(m.data)
            sent += 1
        if not opts.loop:
            return sent


def play(opts: PlayOptions) -> int:
    """Play the bag; returns 0 when done (or 130 on SIGINT/SIGTERM). BagError for a bad bag."""
    def warn(text: str) -> None:
        print(f'[msbs bag play] warning: {text}', file=sys.stderr, flush=True)

    info = read_bag_info(opts.path, check_types=True, allow_damaged=opts.allow_damaged, warn=warn)
    bag = info.path
    topics = _playable_topics(info, opts, warn)

    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions

    def on_term(_signum: int, _frame: object) -> None:
        raise KeyboardInterrupt

    old = {s: signal.signal(s, on_term) for s in (signal.SIGINT, signal.SIGTERM)}  # even where SIGINT was ignored
    transport.configure()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(opts.node_name)
    executor = EventsExecutor()
    executor.add_node(node)
    clock = _BagClock(info.start + int(opts.start_offset * 1e9), opts.rate, opts.start_paused)
    step = _controls(node, clock, opts)

    try:
        pubs = _publishers(node, topics, warn)
        out = _ClockOut(node, clock, executor, opts.clock_hz)
        if opts.start_paused:
            print(f'[msbs bag play] paused; resume with `msbs bag ctl {opts.node_name} resume`', file=sys.stderr,
                  flush=True)
        sent = _send(info, list(topics), opts, pubs, clock, step, out, executor)
        from rclpy.duration import Duration
        for pub in pubs.values():
            pub.wait_for_all_acked(Duration(seconds=2.0))
        print(f'[msbs bag play] published {sent} messages from {bag}', file=sys.stderr, flush=True)
    except KeyboardInterrupt:
        return 130
    finally:
        executor.shutdown(timeout_sec=0.5)
        node.destroy_node()
        rclpy.try_shutdown()
        for s, handler in old.items():
            signal.signal(s, handler)
    return 0
