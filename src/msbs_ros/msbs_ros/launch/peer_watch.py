"""The peer watch of a partial launch (``msbs launch --only``): the link to the other side, seen from this side.

``python -m msbs_ros.launch.peer_watch --timeout S [--until-done] TOPIC=TYPE ...``: subscribes (raw, best effort,
depth 1: compatible with any publisher, nothing deserialised) to the periodic topics this side receives from the
nodes of the other side.  Once one of them has carried a message after the experiment driver's schedule (the
run has started; ``--no-driver``: after start-up, for a run without an experiment), a silence of ``--timeout``
seconds on any of them ends the watch with :data:`EXIT_PEER_LOST` and an ERROR line naming the topic.  With
``--until-done`` (the side without the experiment driver) the driver's end-of-run message on
:data:`msbs_ros.topics.EXPERIMENT_DONE` ends it with 0: the peers ended the run cleanly.
"""
from __future__ import annotations

import argparse
import signal
import sys
import time

from msbs_ros import transport

#: exit code of a side whose peer went quiet (see the README's exit codes)
EXIT_PEER_LOST = 6


class PeerWatch:
    """The watched topics' latest messages on ``node`` and the driver's end of the run."""

    def __init__(self, node, watch: list[str], no_driver: bool) -> None:
        from geometry_msgs.msg import WrenchStamped
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String

        from msbs_ros import qos, topics
        from msbs_ros.topics import message_class

        self.log = node.get_logger()
        self.last: dict[str, float] = {}  #: topic -> monotonic time of its latest message (of the start, once started)
        self.watched = [item.partition('=')[0] for item in watch]
        self.done = False  #: the experiment driver ended the run
        self.scheduled = no_driver  #: the driver's schedule came (the run starts after it)
        lossy = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        for item in watch:
            topic, _, type_name = item.partition('=')
            node.create_subscription(message_class(type_name), topic, lambda _m, t=topic: self.on_message(t), lossy,
                                     raw=True)
        node.create_subscription(String, topics.EXPERIMENT_DONE, self.on_done, qos.EVENTS)
        # the driver's schedule (the plant starts on its first external wrench): the run starts after it
        node.create_subscription(WrenchStamped, topics.EXTERNAL_WRENCH, self.on_schedule, qos.COMMANDS)

    def on_message(self, topic: str) -> None:
        now = time.monotonic()
        if not self.scheduled:
            return  # messages before the experiment's schedule (start-up) do not start the run
        if not self.last:  # the run started: from now on every watched topic has to keep coming
            self.log.info(f'run started: first message on {topic}')
            self.last.update({t: now for t in self.watched})
        self.last[topic] = now

    def on_schedule(self, _msg) -> None:
        self.scheduled = True

    def on_done(self, msg) -> None:
        self.done = True
        self.log.info(f'the experiment driver ended the run ({msg.data or "no run id"})')

    def quiet(self, now: float, timeout: float) -> list[tuple[float, str]]:
        """(s of silence, topic) of every watched topic quiet for more than ``timeout`` s at ``now``."""
        return [(now - t, topic) for topic, t in self.last.items() if now - t > timeout]

    def run(self, executor, timeout: float, until_done: bool, stopped) -> int:
        """Spin until ``stopped()``, the driver's end (``until_done``: 0) or a peer lost (:data:`EXIT_PEER_LOST`)."""
        import rclpy

        while not stopped() and rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
            if until_done and self.done:
                return 0
            now = time.monotonic()
            if self.quiet(now, timeout):
                # a watch that lost the CPU for a while wakes with messages queued (the driver's end among them):
                # take them all before judging the peer lost
                for _ in range(1000):
                    executor.spin_once(timeout_sec=0.0)
                if until_done and self.done:
                    return 0
            quiet = self.quiet(now, timeout)
            if quiet:
                idle, topic = max(quiet)
                self.log.error(f'peer lost: no message on {topic} for {idle:.1f} s (peer timeout {timeout:g} s)')
                return EXIT_PEER_LOST
        return 0


def main(argv=None) -> int:
    import rclpy
    from rclpy.parameter import Parameter

    from msbs_ros.process import launcher_gone, make_executor, take_priority, tie_to_launcher

    tie_to_launcher()
    take_priority()  # the chain's (launch/graph.py): a watch starved by a SCHED_FIFO rig cannot tell a peer's end
    ap = argparse.ArgumentParser(prog='peer_watch')
    ap.add_argument('--timeout', type=float, default=5.0)
    ap.add_argument('--until-done', action='store_true')
    ap.add_argument('--no-driver', action='store_true', help='no experiment: the run starts with the first message')
    ap.add_argument('watch', nargs='*', metavar='TOPIC=TYPE')
    args = list(sys.argv[1:] if argv is None else argv)
    cut = args.index('--ros-args') if '--ros-args' in args else len(args)
    a, ros_args = ap.parse_args(args[:cut]), args[cut:]
    transport.configure()
    rclpy.init(args=['peer_watch', *ros_args])
    # a /clock reader like every node of the loop (the plant waits until the loop's nodes have one)
    node = rclpy.create_node('peer_watch', parameter_overrides=[Parameter('use_sim_time', value=True)])
    watch = PeerWatch(node, a.watch, a.no_driver)
    stop = {'flag': False}
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.update(flag=True))
    executor = make_executor()
    executor.add_node(node)
    node.get_logger().info(f'watching {", ".join(watch.watched) or "nothing"} (peer timeout {a.timeout:g} s)')
    try:
        return watch.run(executor, a.timeout, a.until_done, lambda: stop['flag'] or launcher_gone())
    finally:
        executor.remove_node(node)
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == '__main__':
    raise SystemExit(main())
