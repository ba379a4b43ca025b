"""plant node: msbs_core.components.plant.Plant behind ROS topics; the clock of the graph.

realtime: a wall-clock timer at ``control_rate`` integrates the elapsed time (RK4 sub-steps, the latest coil
currents held) and publishes the true state; the latency from a state (pose sample) to the currents computed
from it arriving here is measured from the currents' stamp and reported on /diagnostics.

lockstep: the plant publishes /clock and the state at t_k, waits until the currents stamped t_k arrive, then
steps to t_{k+1} and publishes again, so the graph runs as fast as it can and every period sees exactly the
inputs of the in-process loop.  Currents stamped for a later period (a pipelined amplifier knows them a transport
delay ahead) are kept until their period comes.  Per period the pose is published first (the next link of the
chain, and the stream the bag tools need complete), /clock every ``clock_every`` periods, the twist only while
someone subscribes to it; the messages are preallocated and refilled.  It starts once its publishers and subscriptions
have matched (and, with
``wait_for_driver``, once the experiment driver's first external-wrench command has arrived).
"""
from __future__ import annotations

import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from msbs_core.errors import InputError
from msbs_core.sim.builders import build_plant
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from msbs_ros import conversions as cv
from msbs_ros import qos, topics
from msbs_ros.diagnostics import ERROR, OK, WARN, Window
from msbs_ros.node_defaults import component_defaults
from msbs_ros.nodes.base import GraphNode, run_node
from msbs_ros.params import ParamSpec

#: s, lockstep start: longest wait for the loop's /clock readers (see PlantNode._wait_clock_readers)
CLOCK_WAIT = 10.0


def specs() -> tuple[ParamSpec, ...]:
    d = component_defaults('plant')
    return (
        ParamSpec('substeps', int(d['substeps']), 'RK4 sub-steps per control period (currents held)', '',
                  bounds=(1, 1000)),
        ParamSpec('initial_pose', [float(v) for v in d['initial_pose']],
                  'pose at start x, y, z (m), roll, pitch, yaw (rad), rig frame', 'm, rad', bounds=(-1.0, 1.0),
                  length=6),
        ParamSpec('wait_for_driver', False, 'lockstep: start only once the experiment driver\'s first external '
                  'wrench command has arrived (the launcher sets it when it runs an experiment)'),
        ParamSpec('clock_every', 10, 'lockstep: publish /clock every this many periods (1: every period). Every '
                  'node runs on the stamps of the data topics, /clock only drives now() (diagnostics stamps, '
                  'sim-time timers); each /clock costs every use_sim_time node a delivery (~60 us of CPU here), so '
                  'every 10th period (10 ms of simulated time at 1 kHz) ran the lockstep graph 15-20 % faster',
                  'periods', bounds=(1, 1000)),
        ParamSpec('start_timeout', 30.0, 'lockstep: give up waiting for the graph after this long (wall clock)',
                  's', bounds=(0.1, 3600.0)),
    )


class PlantNode(GraphNode):
    def __init__(self) -> None:
        super().__init__(topics.PLANT, specs())
        p = self.params
        self.plant = build_plant(self.node_config('plant', {'substeps': p['substeps']}))
        self.plant.reset(np.array(p['initial_pose']))
        stream = self.stream_qos()
        self.pose_pub = self.create_publisher(PoseStamped, topics.TRUE_POSE, stream)
        self.twist_pub = self.create_publisher(TwistStamped, topics.TRUE_TWIST, stream)
        self.events_pub = self.create_publisher(DiagnosticArray, topics.PLANT_EVENTS, qos.EVENTS)
        self.clock_pub = self.create_publisher(Clock, topics.CLOCK, qos.CLOCK) if self.lockstep else None
        self.currents_sub = self.create_subscription(JointState, topics.COIL_CURRENTS, self.on_currents, stream)
        self.wrench_sub = self.create_subscription(WrenchStamped, topics.EXTERNAL_WRENCH, self.on_wrench,
                                                   qos.COMMANDS)
        self.currents = np.zeros(len(topics.COIL_NAMES))
        self.latency = Window()
        self.tick_error = Window()  #: realtime: how late each tick started, s
        self._fresh = False
        self.wrench_commands = 0
        self.k = 0
        self._period_ns = 0  # stamp of the state last published (lockstep: the period awaiting its currents)
        self._last_tick: float | None = None
        self._t_wall_start = time.monotonic()
        self.touchdowns = 0
        self.started = False
        self._clock_every = int(p['clock_every'])
        self._early: dict[int, list[float]] = {}  #: lockstep: currents that arrived before their period
        self._pose_msg = cv.pose_stamped(0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
        self._twist_msg = cv.twist_stamped(0, (0.0,) * 3, (0.0,) * 3)
        self._clock_msg = Clock()
        self._coils = list(topics.COIL_NAMES)
        self._n_currents = 0

    # -- start ----------------------------------------------------------------------------------------------
    def start(self, executor, stopped=lambda: False) -> None:
        if not self.lockstep:
            self.plant.reset(np.array(self.params['initial_pose']), t=self.core_time(self.now_ns()))
            self._next_tick = time.monotonic()
            self.poll = self._poll_realtime
            self.started = True
            return
        self.health.set_level(WARN, 'waiting for the graph to match')
        timeout = self.params['start_timeout']
        if not self.wait_matched([self.pose_pub, self.currents_sub], timeout, executor, stopped):
            self.health.set_level(ERROR, f'no sensor / amplifier matched within {timeout} s')
            self.get_logger().error(f'lockstep start: {topics.TRUE_POSE} has no subscriber or '
                                    f'{topics.COIL_CURRENTS} no publisher after {timeout} s')
            self.request_exit(3)
            return
        self._wait_clock_readers(executor, min(timeout, CLOCK_WAIT), stopped)
        if self.params['wait_for_driver']:
            deadline = time.monotonic() + timeout
            while (self.wrench_commands == 0 and time.monotonic() < deadline and self.exit_code is None
                   and not stopped()):
                executor.spin_once(timeout_sec=0.02)
            if self.wrench_commands == 0:
                self.get_logger().error(f'lockstep start: no command on {topics.EXTERNAL_WRENCH} after {timeout} s')
                self.request_exit(3)
                return
        self.started = True
        self.health.set_level(OK, 'running (lockstep)')
        self._t_wall_start = time.monotonic()
        self.publish_state()

    def _clock_readers_ready(self) -> bool:
        """Every node of the loop (sensor, controller, amplifier: found on the loop's topics) has a /clock
        reader in the graph, and our /clock publisher has matched at least as many readers."""
        loop = set()
        for topic in (topics.MEASURED_POSE, topics.CURRENT_COMMAND):
            for info in (*self.get_publishers_info_by_topic(topic), *self.get_subscriptions_info_by_topic(topic)):
                loop.add((info.node_namespace, info.node_name))
        for info in self.get_publishers_info_by_topic(topics.COIL_CURRENTS):
            loop.add((info.node_namespace, info.node_name))
        clock = {(i.node_namespace, i.node_name) for i in self.get_subscriptions_info_by_topic(topics.CLOCK)}
        has_controller = bool(self.get_subscriptions_info_by_topic(topics.MEASURED_POSE))
        return has_controller and loop <= clock and self.clock_pub.get_subscription_count() >= len(clock)

    def _wait_clock_readers(self, executor, timeout: float, stopped) -> None:
        """lockstep: before the first state, wait (at most ``timeout``) until the loop's nodes receive /clock.

        Discovery matches every pair of endpoints on its own (0.15 s or 2.7 s here): a node whose /clock reader
        matches late sees sim time 0 while stamps run ahead, and a node that checks stamps against its clock
        (the controller refuses measurements more than 1 s ahead) would stall the loop.  A node on the loop's
        topics without use_sim_time never gets a /clock reader: then the plant starts after ``timeout``.
        """
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not stopped() and self.exit_code is None:
            if self._clock_readers_ready():
                return
            executor.spin_once(timeout_sec=0.02)
        if not self._clock_readers_ready():
            self.get_logger().warning(f'lockstep start: not every node of the loop has matched {topics.CLOCK} '
                                      f'after {timeout:g} s; starting anyway')

    # -- inputs ---------------------------------------------------------------------------------------------
    def on_wrench(self, msg: WrenchStamped) -> None:
        try:
            w = cv.wrench_from_msg(msg, topics.EXTERNAL_WRENCH)
        except InputError as exc:
            self.health.count('wrench commands rejected')
            self.health.set_level(WARN, str(exc))
            return
        t_eff = self.core_time(cv.stamp_to_ns(msg.header.stamp))
        if self.started and t_eff < self.plant.t - 1e-9:
            self.health.count('wrench commands late')  # applied now: the run is no longer reproducible
        self.plant.set_external_wrench(w, t_eff)
        self.wrench_commands += 1

    def _read_currents(self, msg: JointState) -> list[float]:
        """The eight currents in coil order; the fast path for the usual message, conversions for the rest."""
        e = msg.effort
        if len(e) == 8 and list(msg.name) == self._coils:
            c = e.tolist()
            if all(map(math.isfinite, c)):
                return c
        return cv.currents_from_msg(msg, topics.COIL_CURRENTS).tolist()

    def on_currents(self, msg: JointState) -> None:
        st = msg.header.stamp
        ns = st.sec * cv.NS + st.nanosec
        try:
            currents = self._read_currents(msg)
        except InputError as exc:
            self.health.count('currents rejected')
            self.health.set_level(WARN, str(exc))
            return
        self._n_currents += 1
        if not self.lockstep:
            self.currents = currents
            self._fresh = self._fresh or ns == self._period_ns
            self.latency.add((self.now_ns() - ns) * 1e-9)
            return
        if not self.started or ns < self._period_ns:
            self.health.count('currents out of step')
            return
        if ns > self._period_ns:
            self._early[ns] = currents
            self.health.count('currents ahead of their period')
            return
        while True:
            self.advance(self.dt, currents)
            self.publish_state()
            if self.exit_code is not None or not self._early:
                return
            currents = self._early.pop(self._period_ns, None)
            if currents is None:
                return

    # -- integration ----------------------------------------------------------------------------------------
    def advance(self, dt: float, currents: np.ndarray) -> None:
        events = self.plant.step(dt, currents)
        self.k += 1
        for event in events:
            self.touchdowns += 1
            self.health.set_level(ERROR, f'touchdown on the {event.surface} at t = {event.t:.4f} s')
            self.get_logger().error(f'touchdown on the {event.surface} at t = {event.t:.6f} s, '
                                    f'position {event.position}')
            arr = DiagnosticArray()
            arr.header.stamp = cv.ns_to_stamp(self.period_ns(event.t) if self.lockstep else self.now_ns())
            arr.status = [DiagnosticStatus(
                level=ERROR, name='touchdown', message=event.surface, hardware_id='msbs_emulated_rig',
                values=[KeyValue(key='surface', value=event.surface), KeyValue(key='t', value=repr(event.t)),
                        *(KeyValue(key=k, value=repr(v)) for k, v in zip('xyz', event.position, strict=True))])]
            self.events_pub.publish(arr)

    def _poll_realtime(self) -> float:
        """Wall-clock schedule of the realtime plant: one tick every dt, drift-free (see GraphNode.poll)."""
        now = time.monotonic()
        if now < self._next_tick:
            return self._next_tick - now
        self.tick_error.add(now - self._next_tick)
        self._next_tick += self.dt
        if now - self._next_tick > 2 * self.dt:  # fell behind by more than two periods: skip, do not burst
            self.health.count('ticks skipped')
            self._next_tick = now + self.dt
        self.on_tick(now)
        return max(0.0, self._next_tick - time.monotonic())

    def on_tick(self, now: float) -> None:
        if self._last_tick is not None:
            # on time: the currents computed from the previous state arrived before this tick
            self.health.count('periods on time' if self._fresh else 'periods late')
            self.advance(now - self._last_tick, self.currents)
        self._fresh = False
        self._last_tick = now
        self.publish_state(self.now_ns())

    def publish_state(self, ns: int | None = None) -> None:
        x = self.plant.state_tuple()
        if ns is None:
            ns = self.period_ns(self.plant.t)
        self._period_ns = ns
        sec, nanosec = divmod(ns, cv.NS)
        # the pose first: it is the next link of the chain; the rest is published while the sensor works
        m = self._pose_msg
        m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
        p, o = m.pose.position, m.pose.orientation
        p.x, p.y, p.z, o.x, o.y, o.z, o.w = x[0:7]
        self.pose_pub.publish(m)
        if self.clock_pub is not None and self.k % self._clock_every == 0:
            c = self._clock_msg.clock
            c.sec, c.nanosec = sec, nanosec
            self.clock_pub.publish(self._clock_msg)
        if self.twist_pub.get_subscription_count():
            # angular velocity body -> rig: w' = w + qw t + q x t, t = 2 q x w (q = vector part)
            qx, qy, qz, qw = x[3:7]
            wx, wy, wz = x[10:13]
            tx, ty, tz = 2.0 * (qy * wz - qz * wy), 2.0 * (qz * wx - qx * wz), 2.0 * (qx * wy - qy * wx)
            tw = self._twist_msg
            tw.header.stamp.sec, tw.header.stamp.nanosec = sec, nanosec
            lin, ang = tw.twist.linear, tw.twist.angular
            lin.x, lin.y, lin.z = x[7:10]
            ang.x = wx + qw * tx + (qy * tz - qz * ty)
            ang.y = wy + qw * ty + (qz * tx - qx * tz)
            ang.z = wz + qw * tz + (qx * ty - qy * tx)
            self.twist_pub.publish(tw)

    def update_health(self) -> None:
        h = self.health
        h.counters['currents'] = self._n_currents
        h.values['t [s]'] = f'{self.plant.t:.6f}'
        h.values['periods'] = str(self.k)
        h.values['touchdowns'] = str(self.touchdowns)
        h.values['wrench commands'] = str(self.wrench_commands)
        if self.lockstep and self.started:
            wall = time.monotonic() - self._t_wall_start
            h.values['real-time factor'] = f'{self.plant.t / wall:.4g}' if wall > 0 else 'nan'
        h.values.update(self.latency.summary('state -> currents latency', 1e3, 'ms'))
        h.values.update(self.tick_error.summary('tick lateness', 1e3, 'ms'))
        ticks = h.counters['periods on time'] + h.counters['periods late']
        if ticks:
            h.values['on-time fraction'] = f'{h.counters["periods on time"] / ticks:.5f}'
        if self.touchdowns == 0 and h.level == WARN and self.started:
            h.set_level(OK, 'running')


def main(args=None) -> int:
    return run_node(PlantNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
