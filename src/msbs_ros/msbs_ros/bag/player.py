"""``msbs bag play``: republish a bag's serialized messages with their original timing (like ``ros2 bag play``).

The bag is checked first (metadata, storage files, message types; see :mod:`msbs_ros.bag.info`), opened
read-only with rosbags' reader, and each recorded topic gets a publisher with the QoS its publishers offered
at record time. Messages go out as the bytes that were recorded (``publish(bytes)``: no decode/re-encode).
"""
from __future__ import annotations

import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from msbs_ros.bag.errors import BagError
from msbs_ros.bag.info import read_bag_info
from msbs_ros.bag.offered_qos import message_class, play_qos

__all__ = ['PlayOptions', 'play']


@dataclass
class PlayOptions:
    """``msbs bag play`` arguments: speed factor, topic subset, loop, /clock rate (Hz, None: no /clock),
    start offset into the bag (s) and a pause after creating the publishers (s, for discovery)."""

    path: Path
    rate: float = 1.0
    topics: Sequence[str] = ()
    loop: bool = False
    clock_hz: float | None = None
    start_offset: float = 0.0
    delay: float = 0.0


def play(opts: PlayOptions) -> int:
    """Play the bag; returns 0 when done (or 130 on SIGINT/SIGTERM). BagError for a bad bag."""
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.errors import ReaderError

    info = read_bag_info(opts.path)
    bag = info.path
    wanted = {t if t.startswith('/') else f'/{t}' for t in opts.topics}
    missing = wanted - {t.name for t in info.topics}
    if missing:
        raise BagError(bag, f'no topic {", ".join(sorted(missing))} in this bag')
    classes = {}
    for t in info.topics:
        if wanted and t.name not in wanted:
            continue
        try:
            classes[t.name] = message_class(t.type)
        except LookupError as exc:
            raise BagError(bag / 'metadata.yaml', f'topic {t.name}: cannot publish: {exc}') from None

    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock

    def on_term(_signum: int, _frame: object) -> None:
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, on_term)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('msbs_bag_player', start_parameter_services=False)
    try:
        try:
            reader = Reader(bag)
            reader.open()
        except ReaderError as exc:
            raise BagError(bag, f'cannot read: {exc}') from None
        try:
            conns = [c for c in reader.connections if c.topic in classes]
            pubs = {c.topic: node.create_publisher(classes[c.topic], c.topic,
                                                   play_qos(c.ext.offered_qos_profiles)) for c in conns}
            clock_pub = node.create_publisher(Clock, '/clock', QoSProfile(depth=10)) if opts.clock_hz else None
            if opts.delay:
                time.sleep(opts.delay)
            first = info.start + int(opts.start_offset * 1e9)
            sent = 0
            while True:
                sent += _play_once(reader, conns, pubs, clock_pub, first, opts)
                if not opts.loop:
                    break
            for pub in pubs.values():
                pub.wait_for_all_acked(Duration(seconds=2.0))
            print(f'[msbs bag play] published {sent} messages from {bag}', file=sys.stderr, flush=True)
        except ReaderError as exc:
            raise BagError(bag, f'cannot read: {exc}') from None
        finally:
            reader.close()
    except KeyboardInterrupt:
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        signal.signal(signal.SIGTERM, old)
    return 0


def _play_once(reader, conns, pubs, clock_pub, first: int, opts: PlayOptions) -> int:
    from rosgraph_msgs.msg import Clock

    period = 1.0 / opts.clock_hz if opts.clock_hz else None
    wall0 = time.monotonic()
    next_clock = wall0

    def bag_now(wall: float) -> int:
        return first + int((wall - wall0) * opts.rate * 1e9)

    def tick(wall: float) -> None:
        nonlocal next_clock
        if clock_pub is not None and wall >= next_clock:
            ns = bag_now(wall)
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
            clock_pub.publish(msg)
            next_clock = wall + period

    sent = 0
    for conn, timestamp, data in reader.messages(connections=conns, start=first):
        target = wall0 + (timestamp - first) / 1e9 / opts.rate
        while (now := time.monotonic()) < target:
            tick(now)
            time.sleep(min(target - now, period or 0.05))
        tick(time.monotonic())
        pubs[conn.topic].publish(bytes(data))
        sent += 1
    return sent
