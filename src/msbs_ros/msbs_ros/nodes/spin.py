"""The spin loop of a graph process: one node (``ros2 run``) or several composed on one executor.

:func:`run_nodes` initialises rclpy (transport chosen by :mod:`msbs_ros.transport`), builds the nodes, connects
the chain endpoints that share the process (:mod:`msbs_ros.nodes.local_bus`), sets the process's priority, runs
every node's :meth:`~msbs_ros.nodes.base.GraphNode.start`, then loops: the nodes' :meth:`poll` when one is due,
the in-process hand-overs, one executor event.  It leaves on SIGINT/SIGTERM, the launcher's death or a node's
exit request, then flushes the reliable publishers (:func:`flush_publishers`) and destroys the nodes.
"""
from __future__ import annotations

import gc
import os
import signal
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import rclpy
from msbs_core.errors import MsbsError
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions

from msbs_ros import transport
from msbs_ros.diagnostics import OK, WARN
from msbs_ros.nodes.base import GraphNode
from msbs_ros.nodes.local_bus import LocalBus
from msbs_ros.process import (
    EXIT_REFUSED,
    hold_cpu_latency,
    launcher_gone,
    make_executor,
    set_realtime_priority,
    tie_to_launcher,
)

#: s a leaving node waits in all for its reliable messages to be acknowledged (:func:`flush_publishers`)
SHUTDOWN_FLUSH = 1.0
#: s between two looks at the launcher while flushing
FLUSH_SLICE = 0.02


class _Stop:
    """SIGINT/SIGTERM caught (our own handling: leave the loop, then destroy the nodes, then shut down, so no
    callback runs and publishes on a context that is already gone), or the launcher gone."""

    def __init__(self) -> None:
        self.signal: int | None = None
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, self.on_signal)

    def on_signal(self, signum, _frame) -> None:
        self.signal = signum

    def __call__(self) -> bool:
        return self.signal is not None or launcher_gone()


def run_nodes(factories: Sequence[Callable[[], GraphNode]], args: Sequence[str] | None = None) -> int:
    """Init rclpy with ``args``, build the nodes, spin them on one executor until shutdown or an exit request.

    One node is the usual ``ros2 run``; several are composed in one process (one executor, no process hop
    between them).  The exit code is the first non-zero one a node asked for.
    """
    tie_to_launcher()
    transport.configure()
    rclpy.init(args=list(sys.argv if args is None else args), signal_handler_options=SignalHandlerOptions.NO)
    nodes: list[GraphNode] = []
    code = 0
    stopped = _Stop()
    try:
        executor = make_executor()
        for factory in factories:
            node = factory()
            nodes.append(node)
            executor.add_node(node)
            node.health.set_level(OK, 'running')
        bus = bind_in_process(nodes)
        for node in nodes:
            take_priority(node)  # after the nodes exist, so the middleware's threads are moved as well
        for node in nodes:
            node.start(executor, stopped)
            if node.params['realtime_priority']:
                set_realtime_priority(node.params['realtime_priority'])  # the threads of the matched endpoints
        # everything built so far lives for the whole run: keep it out of the collector's scans, so a full
        # collection (tens of ms with numpy, rclpy and the message classes loaded) never stalls a period
        gc.collect()
        gc.freeze()
        profiler = start_profile()
        spin(executor, nodes, bus, stopped)
        code = next((n.exit_code for n in nodes if n.exit_code), 0)
        end_profile(profiler, nodes)
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    except MsbsError as exc:
        name = nodes[-1].get_name() if nodes else 'node'
        print(f'{name}: error: {exc}', file=sys.stderr)
        code = EXIT_REFUSED
    finally:
        leave(nodes)
    return code


def bind_in_process(nodes: Sequence[GraphNode]) -> LocalBus:
    """The bus of the chain endpoints the process's nodes share (none with ``$MSBS_IN_PROCESS=0``); each node's
    in-process inputs in its /diagnostics."""
    bus = LocalBus()
    in_process = bus.bind(nodes) if os.environ.get(IN_PROCESS_ENV, '1') != '0' else {}
    for node in nodes:
        mine = [topic for topic, names in in_process.items() if node.get_name() in names]
        node.health.values['in-process inputs'] = ', '.join(mine) if mine else 'none'
    return bus


def take_priority(node: GraphNode) -> None:
    """The node's ``realtime_priority`` (SCHED_FIFO) and, realtime, the CPU wake-up latency hold; what could not
    be had is a warning line and a /diagnostics value."""
    priority = node.params['realtime_priority']
    if not priority:
        return
    problem = set_realtime_priority(priority)
    node.health.values['realtime priority'] = str(priority) if problem is None else f'not set: {problem}'
    if problem is not None:
        node.get_logger().warning(problem)
    if node.mode == 'realtime' and node.params['cpu_latency_hold']:
        problem = hold_cpu_latency()
        node.health.values['cpu wake-up latency'] = '0 us held' if problem is None else f'not held: {problem}'
        if problem is not None:
            node.get_logger().warning(problem)


def spin(executor, nodes: Sequence[GraphNode], bus: LocalBus, stopped: Callable[[], bool]) -> None:
    """The loop: the polls when one is due, the in-process hand-overs, one executor event; until shutdown,
    ``stopped()`` or a node's exit request."""
    polls = [n.poll for n in nodes]
    next_poll = 0.0
    while rclpy.ok() and not stopped() and all(n.exit_code is None for n in nodes):
        # the polls run when one of them is due, not once per event: spin_once takes one event, and a period of
        # a composed chain is several events
        now = time.monotonic()
        if now >= next_poll:
            next_poll = now + min((p() for p in polls), default=0.1)
        bus.deliver()  # the messages handed over in process, before waiting for the middleware's
        try:
            executor.spin_once(timeout_sec=0.0 if bus.pending else min(0.1, max(0.0, next_poll - time.monotonic())))
        except RuntimeError:
            if rclpy.ok():
                raise
            return  # the context was shut down while spin_once waited


def leave(nodes: Sequence[GraphNode]) -> None:
    """The nodes say they are shutting down, flush their reliable publishers, are destroyed; rclpy shuts down."""
    for node in nodes:
        try:
            node.health.set_level(WARN, 'shutting down')
            node.publish_health()
        except Exception:  # noqa: BLE001,S110 - context may be gone already
            pass
    flush_publishers(nodes, SHUTDOWN_FLUSH)
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown()


#: environment variable: 0 turns the in-process hand-over of composed nodes off (every message through DDS, as
#: between processes; a developer's switch for comparing the two)
IN_PROCESS_ENV = 'MSBS_IN_PROCESS'

#: environment variable naming a folder: every node process writes a cProfile of its spin loop there
PROFILE_ENV = 'MSBS_PROFILE'


def start_profile():
    """A running cProfile.Profile if ``$MSBS_PROFILE`` names a folder (a developer's tool: what a node's periods
    cost, e.g. ``MSBS_PROFILE=/tmp/prof msbs launch ...`` then ``python -m pstats /tmp/prof/plant.prof``; the
    profiler slows the node, so realtime figures of a profiled run mean little); else None."""
    if not os.environ.get(PROFILE_ENV):
        return None
    import cProfile

    profiler = cProfile.Profile()
    profiler.enable()
    return profiler


def end_profile(profiler, nodes) -> None:
    if profiler is None:
        return
    profiler.disable()
    folder = Path(os.environ[PROFILE_ENV])
    name = '+'.join(n.get_name() for n in nodes)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        profiler.dump_stats(str(folder / f'{name}.prof'))
        print(f'{name}: profile written to {folder / f"{name}.prof"}', file=sys.stderr)
    except OSError as exc:
        print(f'{name}: {PROFILE_ENV}: cannot write the profile: {exc}', file=sys.stderr)


def flush_publishers(nodes, timeout: float, abandon: Callable[[], bool] = launcher_gone) -> None:
    """Wait (``timeout`` s in all) until every reliable subscriber acknowledged what the nodes published: what a
    publisher has not delivered when its process exits is lost, and an observer below a SCHED_FIFO chain (the
    recorder) may be far behind it.  A subscriber that died without leaving the graph (SIGKILL) never
    acknowledges: then the wait ends at ``timeout``.  Best-effort publishers return at once.  The wait ends as
    soon as ``abandon()`` says so (by default: the launcher died, and the recorder with the rest of the launch:
    an orphan leaves at once)."""
    deadline = time.monotonic() + timeout
    for node in nodes:
        for pub in list(node.publishers):
            while True:
                left = deadline - time.monotonic()
                if left <= 0 or abandon():
                    return
                try:
                    if pub.wait_for_all_acked(Duration(nanoseconds=int(min(left, FLUSH_SLICE) * 1e9))):
                        break
                except Exception:  # noqa: BLE001 - context may be gone already (shutdown by a signal)
                    return


def run_node(node_class: type[GraphNode], args: Sequence[str] | None = None) -> int:
    """``main(args)`` of one node: :func:`run_nodes` with that node alone."""
    return run_nodes([node_class], args)
