"""What every node of the graph shares: the time mode, declared parameters, /diagnostics, the spin loop.

A node subclasses :class:`GraphNode`, lists its :class:`~msbs_ros.params.ParamSpec` entries, builds its core
component from them, and wires messages to calls of that component; nothing else.  ``run_node(cls, args)`` is
the body of every ``main(args=None)``: ``rclpy.init(args=args)`` (so ``--ros-args`` params files, remaps,
``__node``, log levels all work), the EventsExecutor driven by ``spin_once`` in a ``while rclpy.ok()`` loop (its
``spin()`` hangs in these wheels), clean shutdown on SIGINT/SIGTERM, and the node's exit code.
"""
from __future__ import annotations

import signal
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from msbs_core.errors import MsbsError
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from msbs_ros import conversions as cv
from msbs_ros import node_defaults, qos, topics
from msbs_ros.diagnostics import ERROR, OK, WARN, NodeHealth
from msbs_ros.params import ParameterSet, ParamSpec

COMMON_PARAMS = (
    ParamSpec('mode', 'realtime', 'time mode: realtime (wall-clock timers) or lockstep (simulated time, /clock '
              'from the plant; also set use_sim_time:=true)', choices=qos.MODES),
    ParamSpec('control_rate', float(node_defaults.run_config()['control']['rate']),
              'control rate: one period of the chain plant -> sensor -> controller -> '
              'amplifier; in lockstep the period of /clock', 'Hz', bounds=(1.0, 20_000.0)),
    ParamSpec('diagnostics_period', 1.0, 'period of the /diagnostics publication (wall clock)', 's',
              bounds=(0.05, 60.0)),
    ParamSpec('realtime_priority', 0, 'SCHED_FIFO priority for every thread of the node process (0: leave the '
              'scheduling alone). A rig runs its control chain this way; on a shared machine it lets the chain '
              'preempt everything else, so it is off by default. Refused by the kernel without CAP_SYS_NICE '
              '(logged, the node runs on)', '', bounds=(0, 98)),
)


def set_realtime_priority(priority: int) -> str | None:
    """Every thread of this process to SCHED_FIFO at ``priority``; returns None or the reason it failed."""
    import os

    try:
        tids = [int(t) for t in os.listdir('/proc/self/task')]
    except OSError as exc:
        return str(exc)
    try:
        for tid in tids:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as exc:
        return f'SCHED_FIFO {priority} refused: {exc}'
    return None


class GraphNode(Node):
    """Base of the graph's nodes.  ``specs``: the node's own parameters (COMMON_PARAMS are added)."""

    def __init__(self, name: str, specs: Sequence[ParamSpec],
                 validate_all: Callable[[dict[str, Any]], str | None] | None = None, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.params = ParameterSet(self, (*COMMON_PARAMS, *specs), on_change=self.on_params_changed,
                                   validate_all=validate_all)
        self.mode: str = self.params['mode']
        self.lockstep = self.mode == 'lockstep'
        if self.lockstep and not self.get_parameter('use_sim_time').value:
            self.get_logger().warning('lockstep mode without use_sim_time:=true: timers and stamps of other nodes '
                                      'will not follow /clock')
        self.dt = 1.0 / self.params['control_rate']
        self._dt_ns = cv.seconds_to_ns(self.dt)
        #: realtime: core time 0 (a node whose core keeps an absolute schedule, the sensor, moves it to its first
        #: input); lockstep: 0, the start of simulated time
        self._origin_ns = 0 if self.lockstep else self.get_clock().now().nanoseconds
        self.health = NodeHealth(self.get_name())
        self.exit_code: int | None = None
        self._diag_pub = self.create_publisher(
            _msg_type(topics.DIAGNOSTICS), topics.DIAGNOSTICS, qos.DIAGNOSTICS)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.params['diagnostics_period'], self.publish_health, clock=self._steady)

    # -- hooks ---------------------------------------------------------------------------------------------
    def on_params_changed(self, changed: dict[str, Any]) -> None:
        """Called after a successful run-time parameter change; override to apply gains, setpoints, ..."""

    def update_health(self) -> None:
        """Called before each /diagnostics publication; override to refresh levels and values."""

    # A node may define ``poll() -> float``: called in the spin loop before every wait; it does the work that is
    # due by the wall clock and returns the seconds until its next deadline (the spin loop waits at most that
    # long for a message).  The plant's realtime clock is one: a 1 kHz rclpy timer costs ~170 us of executor
    # time per tick here, a deadline in the loop that already waits for messages costs nothing extra.

    # -- helpers -------------------------------------------------------------------------------------------
    def node_config(self, component: str, values: dict[str, Any] | None = None):
        """The run configuration with this node's parameter ``values`` and its ``control_rate`` merged in."""
        return node_defaults.node_config(component, {**(values or {}), 'control_rate': self.params['control_rate']})

    def stream_qos(self):
        return qos.profile('stream', self.mode)

    def core_time(self, ns: int) -> float:
        """A message stamp -> the core's time t (s).

        lockstep: the period index k = stamp / dt and t = k * dt, the very float the in-process simulation's
        plant time is (t0 = 0 plus k periods); realtime: seconds since this node's time origin, so the floats stay
        small and every node compares its own stamps consistently.
        """
        if self.lockstep:
            return round(ns / self._dt_ns) * self.dt
        return (ns - self._origin_ns) * 1e-9

    def period_ns(self, t: float) -> int:
        """Core time t -> a stamp (inverse of :meth:`core_time`)."""
        if self.lockstep:
            return round(t / self.dt) * self._dt_ns
        return self._origin_ns + cv.seconds_to_ns(t)

    def now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def publish_health(self) -> None:
        try:
            self.update_health()
        except Exception as exc:  # noqa: BLE001 - health must not kill the node
            self.health.set_level(ERROR, f'health update failed: {exc}')
        self.health.values['mode'] = self.mode
        self.health.counters['parameter changes rejected'] = self.params.rejected
        self._diag_pub.publish(self.health.to_msg(self.now_ns()))

    def request_exit(self, code: int = 0) -> None:
        """Leave the spin loop after the current callback; ``main`` returns ``code``."""
        self.exit_code = code

    def wait_matched(self, endpoints: Sequence[Any], timeout: float, executor,
                     stopped: Callable[[], bool] = lambda: False) -> bool:
        """Spin until every publisher has a matched subscription and every subscription a matched publisher.

        Discovery takes 0.15 s or 2.7 s here; the lockstep plant must not publish its first state before the
        graph can carry it.  Returns False on timeout.
        """
        deadline = time.monotonic() + timeout
        while rclpy.ok() and time.monotonic() < deadline and not stopped():
            if all(_matched(e) for e in endpoints):
                return True
            executor.spin_once(timeout_sec=0.02)
        return all(_matched(e) for e in endpoints)


def _matched(endpoint: Any) -> bool:
    if hasattr(endpoint, 'get_subscription_count'):
        return endpoint.get_subscription_count() > 0
    return endpoint.get_publisher_count() > 0


def _msg_type(topic: str):
    from diagnostic_msgs.msg import DiagnosticArray
    assert topic == topics.DIAGNOSTICS
    return DiagnosticArray


def make_executor(context=None):
    from rclpy.experimental import EventsExecutor
    return EventsExecutor(context=context)


def run_node(node_class: type[GraphNode], args: Sequence[str] | None = None) -> int:
    """Init rclpy with ``args`` (``sys.argv`` if None), build the node, spin it until shutdown or exit request."""
    # our own SIGINT/SIGTERM handling: leave the loop, then destroy the node, then shut down, so no callback
    # runs (and publishes) on a context that is already gone
    rclpy.init(args=list(sys.argv if args is None else args), signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    stop = {'signal': None}

    def on_signal(signum, _frame):
        stop['signal'] = signum

    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, on_signal)
    try:
        executor = make_executor()
        node = node_class()
        executor.add_node(node)
        node.health.set_level(OK, 'running')
        priority = node.params['realtime_priority']
        if priority:
            # after the node exists, so the middleware's threads (created by then) are moved as well
            problem = set_realtime_priority(priority)
            node.health.values['realtime priority'] = str(priority) if problem is None else f'not set: {problem}'
            if problem is not None:
                node.get_logger().warning(problem)
        start = getattr(node, 'start', None)
        if start is not None:
            start(executor, lambda: stop['signal'] is not None)
        poll = getattr(node, 'poll', None)
        while rclpy.ok() and node.exit_code is None and stop['signal'] is None:
            try:
                if poll is None:
                    executor.spin_once(timeout_sec=0.1)
                else:
                    # a node with its own wall-clock schedule: wait for messages until its next deadline
                    wait = poll()
                    executor.spin_once(timeout_sec=min(0.1, max(0.0, wait)))
            except RuntimeError:
                if rclpy.ok():
                    raise
                break  # the context was shut down (SIGINT/SIGTERM) while spin_once waited
        code = node.exit_code or 0
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    except MsbsError as exc:
        print(f'{node_class.__name__}: error: {exc}', file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            try:
                node.health.set_level(WARN, 'shutting down')
                node.publish_health()
            except Exception:  # noqa: BLE001,S110 - context may be gone already
                pass
            node.destroy_node()
        rclpy.try_shutdown()
    return code
