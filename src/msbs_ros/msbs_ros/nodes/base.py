"""What every node of the graph shares: parameters, time, /diagnostics, the safety plumbing.

A node subclasses :class:`GraphNode`, lists its :class:`~msbs_ros.params.ParamSpec` entries, builds its core
component with :mod:`msbs_core.sim.builders`, and wires messages to calls of that component; it may override
:meth:`GraphNode.start` (before the first period) and :meth:`GraphNode.poll` (work due by the wall clock).  Time
is period indexed in both modes: a stamp is ``k * dt`` of simulated time (``use_sim_time``; the plant publishes
/clock), so a realtime run and a lockstep run carry the very same stamps (see ``nodes/README.md``).  The spin
loop that runs the nodes is :mod:`msbs_ros.nodes.spin`.
"""
from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from msbs_core.errors import InputError
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from msbs_ros import conversions as cv
from msbs_ros import node_defaults, qos, topics
from msbs_ros.diagnostics import ERROR, OK, WARN, NodeHealth
from msbs_ros.nodes.local_bus import ChainPublisher, ChainSubscription
from msbs_ros.params import ParameterSet, ParamSpec
from msbs_ros.process import EXIT_OK, EXIT_REFUSED, set_realtime_priority

#: s a poll() without deadlines asks the spin loop to wait at most
IDLE_POLL = 0.1

#: /diagnostics key: t of the first period a realtime chain node skipped (like the plant's first deadline miss,
#: the run may part from lockstep from there on)
FIRST_SKIP = 'first skipped period at t [s]'


def common_params() -> tuple[ParamSpec, ...]:
    """The parameters every node declares (its own come after them); the control rate's default is the run
    configuration's, read when a node is built, never at import."""
    return (
        ParamSpec('mode', 'realtime', 'time mode: realtime (paced by the wall clock, deadlines) or lockstep '
                  '(each period waits for its inputs)', choices=qos.MODES),
        ParamSpec('control_rate', float(node_defaults.run_config()['control']['rate']),
                  'control rate: one period of the chain plant -> sensor -> controller -> amplifier', 'Hz',
                  bounds=(1.0, 20_000.0)),
        ParamSpec('diagnostics_period', 1.0, 'period of the /diagnostics publication (wall clock)', 's',
                  bounds=(0.05, 60.0)),
        ParamSpec('sample_rate', 50.0, 'rate of the sampled copies of the streams (topics .../sampled) for viewers, '
                  'in simulated time (rounded to whole periods)', 'Hz', bounds=(0.1, 1000.0)),
        ParamSpec('realtime_priority', 0, 'SCHED_FIFO priority of every thread of the process (0: unchanged)', '',
                  bounds=(0, 98)),
        ParamSpec('cpu_latency_hold', True, 'realtime with realtime_priority > 0: hold the kernel\'s CPU wake-up '
                  'latency request (/dev/cpu_dma_latency) at 0 us while the node runs (idle CPUs poll instead of '
                  'sleeping)'),
    )


def preflight_specs() -> tuple[ParamSpec, ...]:
    """The realtime preflight's parameters (nodes/preflight.py) of both nodes that run a rig's schedule (the plant,
    the rig node): ``preflight`` (s judged), ``preflight_slack`` (s), ``force``."""
    return (
        ParamSpec('preflight', 1.0, 'realtime: the first this many seconds of the schedule are judged; the run is '
                  'refused (exit 2) when the chain\'s round trip p99 does not fit the budget (0: no preflight)', 's',
                  bounds=(0.0, 60.0)),
        ParamSpec('preflight_slack', 0.0, 'realtime preflight: the round trip p99 must fit the budget with this '
                  'much to spare', 's', bounds=(0.0, 1.0)),
        ParamSpec('force', False, 'realtime: run on after a failed preflight (with a warning) instead of refusing'),
    )


def conclude_preflight(node, preflight, before_refusal: Callable[[], None] | None = None) -> None:
    """The verdict of the realtime preflight (nodes/preflight.py) of ``node``: passed, one info line; failed with
    ``force``, a warning line and WARN; failed, ``before_refusal()`` (a rig ramps its currents down) and exit 2
    with the verdict.  Its figures go into the node's /diagnostics."""
    preflight.done = True
    force = node.params['force']
    verdict = preflight.verdict(force=force)
    node.health.values.update(preflight.values())
    if preflight.passed():
        node.get_logger().info(verdict)
    elif force:
        node.get_logger().warning(verdict)
        node.health.set_level(WARN, 'realtime preflight failed; running on (force)')
    else:
        if before_refusal is not None:
            before_refusal()
        node.fail(EXIT_REFUSED, verdict)


#: the node name rmw reports for an endpoint discovered before its node's name
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'


class PublisherGuard:
    """Who may publish on a chain topic: exactly one publisher whose node name is in ``expected``.

    :meth:`check` (called twice a second) lists the publishers the graph shows; any other one (another node
    name, or a second node of an expected name) is a stray: named once in the log and kept on /diagnostics.
    rclpy here gives no publisher identity per message, so a stray's messages are kept out by the chain's own
    rules (one message per period, ordered stamps on the period grid) and the stray is reported ERROR.
    """

    def __init__(self, node: GraphNode, topic: str, expected: Sequence[str]) -> None:
        self.node, self.topic, self.expected = node, topic, tuple(expected)
        self.strays: dict[str, str] = {}  #: 'ns/name' -> first seen (wall time string)

    def check(self) -> list[str]:
        infos = self.node.get_publishers_info_by_topic(self.topic)
        # an endpoint whose node is not known yet (discovery in progress) is judged once it is
        names = [f'{i.node_namespace.rstrip("/")}/{i.node_name}' for i in infos if i.node_name != UNKNOWN_NODE]
        trusted = next((n for n in names if n.rsplit('/', 1)[-1] in self.expected), None)
        strays = [n for n in names if n != trusted] + ([trusted] * (names.count(trusted) - 1) if trusted else [])
        for name in strays:
            if name not in self.strays:
                self.strays[name] = time.strftime('%H:%M:%S')
                self.node.get_logger().error(f'{self.topic}: unexpected publisher {name} (expected one of '
                                             f'{", ".join(self.expected)}); its messages are not trusted')
        return strays


class GraphNode(Node):
    """Base of the graph's nodes.  ``specs``: the node's own parameters (:func:`common_params` come first)."""

    follows_pause = True  #: listens to the plant's paused topic (the plant, which decides, does not)
    #: resets on the plant's epoch topic and acknowledges (a node with simulation state defines on_reset)
    follows_reset = False

    def __init__(self, name: str, specs: Sequence[ParamSpec],
                 validate_all: Callable[[dict[str, Any]], str | None] | None = None, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.params = ParameterSet(self, (*common_params(), *specs), on_change=self.on_params_changed,
                                   validate_all=validate_all)
        self.mode: str = self.params['mode']
        self.lockstep = self.mode == 'lockstep'
        if not self.get_parameter('use_sim_time').value:
            self.get_logger().warning('use_sim_time is false: stamps of this node will not follow the plant\'s '
                                      '/clock (the launcher sets use_sim_time:=true in both modes)')
        self.dt = 1.0 / self.params['control_rate']
        self.dt_ns = cv.seconds_to_ns(self.dt)
        self.health = NodeHealth(self.get_name())
        self.exit_code: int | None = None
        self.publisher_guards: list[PublisherGuard] = []
        self.chain_publishers: list[Any] = []  #: see create_chain_publisher
        self.chain_subscriptions: list[Any] = []  #: see create_chain_subscription
        #: resolved chain topic -> the nodes of this process that take it in process (set by LocalBus.bind)
        self.in_process: dict[str, list[str]] = {}
        self._rejected_since_report = 0
        self._newest_ns = 0  #: the newest chain stamp taken (see stamp_problem)
        self._diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS)
        self.steady_clock = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.params['diagnostics_period'], self.publish_health, clock=self.steady_clock)
        self.create_timer(0.5, self._check_guards, clock=self.steady_clock)
        self.paused = False  #: the plant paused the simulation: wall-clock watchdogs hold (see on_pause_changed)
        if self.follows_pause:
            from std_msgs.msg import Bool
            self.create_subscription(Bool, topics.PLANT_PAUSED, self._on_paused, qos.EVENTS)
        self.epoch = 0  #: the simulation's epoch: 0 at start, n after the plant's n-th reset
        if self.follows_reset:
            from diagnostic_msgs.msg import KeyValue
            from std_msgs.msg import UInt32
            self._ack_pub = self.create_publisher(KeyValue, topics.RESET_ACK, qos.EVENTS)
            self.create_subscription(UInt32, topics.PLANT_EPOCH, self._on_epoch, qos.EVENTS)

    # -- hooks ---------------------------------------------------------------------------------------------
    def on_params_changed(self, changed: dict[str, Any]) -> None:
        """Called after a successful run-time parameter change; override to apply gains, setpoints, ..."""

    def update_health(self) -> None:
        """Called before each /diagnostics publication; override to refresh levels and values."""

    def on_pause_changed(self, paused: bool) -> None:
        """Called when the plant pauses or resumes; a node with a wall-clock watchdog re-arms it on resume."""

    def _on_paused(self, msg) -> None:
        if bool(msg.data) != self.paused:
            self.paused = bool(msg.data)
            self.on_pause_changed(self.paused)

    def on_reset(self) -> None:
        """Called on a new epoch ``self.epoch`` (the plant reset the simulation to t = 0): put the component and
        every piece of period-sequence state back to how the node started; the acknowledgement follows."""

    def _on_epoch(self, msg) -> None:
        from diagnostic_msgs.msg import KeyValue

        epoch = int(msg.data)
        if epoch <= self.epoch:
            return  # a transient-local replay of an epoch this node has had already
        self.epoch = epoch
        self._newest_ns = 0
        try:
            self.on_reset()
        except Exception as exc:  # noqa: BLE001 - no acknowledgement: the plant's reset names this node
            self.get_logger().error(f'reset to epoch {epoch} failed: {exc}')
            self.health.set_level(ERROR, f'reset to epoch {epoch} failed: {exc}')
            return
        self.health.count('resets')
        self.health.values['epoch'] = str(epoch)
        if self.health.level == ERROR:  # a touchdown's or a watchdog's error was of the old epoch
            self.health.set_level(OK, f'reset to t = 0 (epoch {epoch})')
        self._ack_pub.publish(KeyValue(key=self.get_fully_qualified_name(), value=str(epoch)))
        self.get_logger().info(f'reset to t = 0 (epoch {epoch})')

    def start(self, executor, stopped: Callable[[], bool] = lambda: False) -> None:
        """Called once by the spin loop after every node of the process exists, before the first period: wait
        for the graph (spin ``executor`` meanwhile; give up when ``stopped()``), then begin.  Default: nothing."""

    def poll(self) -> float:
        """Called by the spin loop whenever a poll is due: do the work due by the wall clock, return the seconds
        until the next deadline (the loop waits at most that long).  Default: no deadlines."""
        return IDLE_POLL

    # -- the chain's endpoints: handed over in process when both ends share one (nodes.local_bus) ------------
    def create_chain_publisher(self, msg_type, topic: str, qos_profile, template=None, sampled: bool = False):
        """A publisher of a chain topic (see :class:`~msbs_ros.nodes.local_bus.ChainPublisher`; ``template``
        builds a message to refill, for its ``loan()``; ``sampled``: also the topic's sampled copy at
        ``sample_rate``)."""
        copy = self.create_publisher(msg_type, topics.sampled(topic), qos.SAMPLE) if sampled else None
        every = round(self.params['control_rate'] / self.params['sample_rate'])
        pub = ChainPublisher(self.create_publisher(msg_type, topic, qos_profile), self.lockstep, template, copy,
                             every)
        self.chain_publishers.append(pub)
        return pub

    def create_chain_subscription(self, msg_type, topic: str, callback, qos_profile):
        """A subscription to a chain topic (see :class:`~msbs_ros.nodes.local_bus.ChainSubscription`)."""
        sub = ChainSubscription(self, self.create_subscription(msg_type, topic, callback, qos_profile), callback,
                                self.lockstep)
        self.chain_subscriptions.append(sub)
        return sub

    # -- names: the graph's topics and services relative to the node's namespace (topics.relative) -------------
    def create_publisher(self, msg_type, topic, *args, **kwargs):
        return super().create_publisher(msg_type, topics.relative(topic), *args, **kwargs)

    def create_subscription(self, msg_type, topic, *args, **kwargs):
        return super().create_subscription(msg_type, topics.relative(topic), *args, **kwargs)

    def create_service(self, srv_type, name, *args, **kwargs):
        return super().create_service(srv_type, topics.relative(name), *args, **kwargs)

    def create_client(self, srv_type, name, *args, **kwargs):
        return super().create_client(srv_type, topics.relative(name), *args, **kwargs)

    def resolved(self, topic: str) -> str:
        """The graph name ``topic`` has for this node (namespace and remappings applied)."""
        return self.resolve_topic_name(topics.relative(topic))

    def get_publishers_info_by_topic(self, topic, no_mangle=False):
        return super().get_publishers_info_by_topic(self.resolved(topic), no_mangle)

    def get_subscriptions_info_by_topic(self, topic, no_mangle=False):
        return super().get_subscriptions_info_by_topic(self.resolved(topic), no_mangle)

    # -- configuration ---------------------------------------------------------------------------------------
    def node_config(self, component: str, values: dict[str, Any] | None = None):
        """The run configuration with this node's parameter ``values`` and its ``control_rate`` merged in."""
        return node_defaults.node_config(component, {**(values or {}), 'control_rate': self.params['control_rate']})

    def stream_qos(self):
        return qos.profile('stream', self.mode)

    def input_qos(self):
        """QoS of this node's subscriptions to the chain (see :func:`msbs_ros.qos.chain_input`)."""
        return qos.chain_input(self.mode)

    # -- time: period-indexed stamps -----------------------------------------------------------------------
    def period_of(self, ns: int) -> int | None:
        """Stamp -> period index k (stamp = k dt), or None if the stamp is not on the period grid."""
        k = round(ns / self.dt_ns)
        return k if abs(ns - k * self.dt_ns) <= self.dt_ns // 1000 else None

    def core_time(self, ns: int) -> float:
        """A stamp -> the core's time t = k dt, the very float the in-process loop uses (k periods from 0)."""
        return round(ns / self.dt_ns) * self.dt

    def period_ns(self, t: float) -> int:
        """Core time t -> its stamp (inverse of :meth:`core_time`)."""
        return round(t / self.dt) * self.dt_ns

    def now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    # -- safety plumbing -----------------------------------------------------------------------------------
    def reject(self, counter: str, reason: str) -> None:
        """Count a rejected input under ``counter``, log the first few, and report WARN until the next report."""
        self.health.count(counter)
        self._rejected_since_report += 1
        n = self.health.counters[counter]
        if n <= 3 or n % 1000 == 0:
            self.get_logger().warning(f'{reason} (rejected so far: {n})')
        self.health.set_level(WARN, reason)

    def stamp_problem(self, topic: str, ns: int, max_future: float) -> str | None:
        """Why a chain message's stamp is refused, or None: off the period grid, or more than ``max_future`` (at
        least 1000 periods) ahead of both this node's clock and the newest stamp it has taken (so a /clock that
        is late, on a loaded machine, does not refuse the chain's own messages)."""
        k = self.period_of(ns)
        if k is None:
            return f'{topic}: stamp {ns * 1e-9:.9f} s is not on the {self.dt * 1e3:g} ms period grid'
        ahead = max(max_future, 1000 * self.dt)
        reference = max(self.now_ns(), self._newest_ns)
        if (ns - reference) * 1e-9 > ahead:
            return f'{topic}: stamp {ns * 1e-9:.6f} s is more than {ahead:g} s ahead of the clock'
        self._newest_ns = max(self._newest_ns, ns)
        return None

    def checked_input(self, topic: str, ns: int, counter: str, parse: Callable[[], Any]) -> Any:
        """``parse()`` of a chain message and its stamp window, or None after :meth:`reject` under ``counter``."""
        try:
            value = parse()
        except InputError as exc:
            self.reject(counter, str(exc))
            return None
        problem = self.stamp_problem(topic, ns, self.params['max_future'])
        if problem:
            self.reject(counter, problem)
            return None
        return value

    def external_wrench(self, msg) -> tuple[Any, float] | None:
        """(wrench (6,) N, N m, effective time s) of an external-wrench command, or None after :meth:`reject`."""
        try:
            w = cv.wrench_from_msg(msg, topics.EXTERNAL_WRENCH)
        except InputError as exc:
            self.reject('wrench commands rejected', str(exc))
            return None
        return w, self.core_time(cv.stamp_to_ns(msg.header.stamp))

    def in_sequence(self, last: int | None, k: int) -> bool:
        """Whether period k may follow period ``last`` (None: nothing yet) on a chain topic: lockstep carries every
        period exactly once and in order from 0, so only the next one is genuine (a stray's message, a duplicate
        or a jump ahead is refused); realtime may lose periods, so any later one is taken.  After a reset the first
        period is 0 in both modes (a message of the epoch before, still in flight, is refused)."""
        if last is None and self.epoch:
            return k == 0
        if self.lockstep:
            return k == (0 if last is None else last + 1)
        return last is None or k > last

    def count_skipped(self, last: int | None, k: int) -> None:
        """Realtime: count the periods between the last one taken and k that never reached this node (superseded
        in the latest-value reader queue, or lost): ``periods skipped`` and the first one's t (:data:`FIRST_SKIP`)
        in /diagnostics."""
        if not self.lockstep and last is not None and k > last + 1:
            self.health.count('periods skipped', k - last - 1)
            self.mark_departure(last + 1)

    def mark_departure(self, k: int | None) -> None:
        """Realtime: period ``k`` went out without its lockstep input (skipped, or filled in by a watchdog): the
        run may part from lockstep from here (the first such period's t is :data:`FIRST_SKIP`)."""
        if k is not None and FIRST_SKIP not in self.health.values:
            self.health.values[FIRST_SKIP] = f'{k * self.dt:.3f}'
            self.publish_health()  # known at once, like the plant's first deadline miss

    def guard(self, topic: str, *expected: str) -> PublisherGuard:
        """Watch ``topic`` for publishers other than one node named in ``expected``."""
        g = PublisherGuard(self, topic, expected)
        self.publisher_guards.append(g)
        return g

    def _check_guards(self) -> None:
        for g in self.publisher_guards:
            strays = g.check()
            if strays:
                self.health.values[f'unexpected publishers on {g.topic}'] = ', '.join(strays)
                self.health.set_level(ERROR, f'unexpected publisher {strays[0]} on {g.topic}')

    def finish_health(self, working: str) -> None:
        """The level at the end of ``update_health``: rejects since the last report (WARN), strays (ERROR, kept by
        _check_guards), else OK with ``working``."""
        if any(g.strays for g in self.publisher_guards):
            return
        if self._rejected_since_report:
            self.health.set_level(WARN, f'{self._rejected_since_report} bad messages rejected since the last report')
        elif self.health.level != ERROR:
            self.health.set_level(OK, working)
        self._rejected_since_report = 0

    def publish_health(self) -> None:
        priority = self.params['realtime_priority']
        if priority:
            set_realtime_priority(priority)  # threads the middleware started since (see set_realtime_priority)
        try:
            self.update_health()
        except Exception as exc:  # noqa: BLE001 - health must not kill the node
            self.health.set_level(ERROR, f'health update failed: {exc}')
        self.health.values['mode'] = self.mode
        self.health.counters['parameter changes rejected'] = self.params.rejected
        self._diag_pub.publish(self.health.to_msg(self.now_ns()))

    def request_exit(self, code: int = EXIT_OK) -> None:
        """Leave the spin loop after the current callback; the process exits with ``code``."""
        if self.exit_code is None:
            self.exit_code = code

    def fail(self, code: int, message: str) -> None:
        """End the node with exit ``code`` (:mod:`msbs_ros.process`), saying why: the log's ERROR line, the
        /diagnostics ERROR (published at once), and the launcher's last line."""
        self.get_logger().error(message)
        self.health.set_level(ERROR, message)
        self.publish_health()
        self.request_exit(code)

    def wait_matched(self, endpoints: Sequence[Any], timeout: float, executor,
                     stopped: Callable[[], bool] = lambda: False) -> bool:
        """Spin until every publisher has a matched subscription and every subscription a matched publisher
        (discovery may take seconds on a loaded machine); False on timeout."""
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


def unmatched(endpoints: Sequence[Any]) -> str:
    """The endpoints still without a peer, named for an error line, with the node the interface table expects
    there: '/a/b (no subscriber: controller), /c (no publisher: amplifier)'."""
    said = []
    for e in endpoints:
        if _matched(e):
            continue
        is_pub = hasattr(e, 'get_subscription_count')
        row = next((t for t in topics.TOPICS if e.topic_name.endswith(t.name)), None)
        peers = ([n for n in row.subscribers if n != 'any'] if is_pub else [row.publisher]) if row else []
        said.append(f'{e.topic_name} (no {"subscriber" if is_pub else "publisher"}'
                    + (f': {", ".join(peers)}' if peers else '') + ')')
    return ', '.join(said) or 'none'


def touchdown_msg(ns: int, surface: str, t: float, position: Sequence[float], hardware_id: str) -> DiagnosticArray:
    """The touchdown event of the interface table: status 'touchdown', message = surface, values surface, t, x, y, z."""
    arr = DiagnosticArray()
    arr.header.stamp = cv.ns_to_stamp(ns)
    arr.status = [DiagnosticStatus(
        level=ERROR, name='touchdown', message=surface, hardware_id=hardware_id,
        values=[KeyValue(key='surface', value=surface), KeyValue(key='t', value=repr(t)),
                *(KeyValue(key=k, value=repr(float(v))) for k, v in zip('xyz', position, strict=True))])]
    return arr


def lost_msg(ns: int, excursion, hardware_id: str) -> DiagnosticArray:
    """The 'lost' event of the interface table: the model left the operating range (components.envelope.Excursion);
    message = the one-line description, values dof, value, centre, limit (SI) and t."""
    arr = DiagnosticArray()
    arr.header.stamp = cv.ns_to_stamp(ns)
    arr.status = [DiagnosticStatus(
        level=ERROR, name='lost', message=excursion.describe(), hardware_id=hardware_id,
        values=[KeyValue(key='dof', value=str(excursion.dof)),
                *(KeyValue(key=k, value=repr(float(getattr(excursion, k))))
                  for k in ('value', 'centre', 'limit', 't'))])]
    return arr
