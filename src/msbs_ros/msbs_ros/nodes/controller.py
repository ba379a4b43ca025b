"""controller node: a control-law plugin (default the six PD loops with allocation and the Eq. 13 estimate) behind
ROS topics.

It steps once per measured pose and once per ``no_sample`` period, at the time of the message's stamp, and
publishes the current commands (and, while subscribed, the wrench demand and estimate) with that stamp.
Setpoints arrive time-stamped on the setpoint topic or as the run-time parameter ``setpoint``; ``kp``/``kd`` and
``bandwidth_hz``/``damping`` are run-time parameters checked by the core's margin analysis.  Realtime safety:
no measured pose for ``stale_timeout`` holds the last command for ``stale_hold``, then zeroes the commands.
"""
from __future__ import annotations

import math
import time

import numpy as np
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, WrenchStamped
from msbs_core.control import registry as controllers
from msbs_core.errors import InputError, MsbsError
from msbs_core.sim.builders import build_controller, build_design, model_spec
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Header

from msbs_ros import conversions as cv
from msbs_ros import node_defaults, qos, topics
from msbs_ros.diagnostics import ERROR, WARN, Window
from msbs_ros.node_defaults import component_defaults
from msbs_ros.nodes.base import GraphNode
from msbs_ros.nodes.spin import run_node
from msbs_ros.params import ParamSpec


def _known_plugin(name: str) -> str | None:
    names = sorted(controllers.available())
    return None if name in names else (f'controller: no plugin {name!r} in entry-point group '
                                       f'{controllers.GROUP}; installed: {", ".join(names)}')


#: parameters every controller node has whatever its law (names only need no design; see launch.graph)
SAFETY_SPECS = (
    ParamSpec('controller', controllers.DEFAULT, 'control-law plugin (entry-point group msbs.controllers): pd '
              '(six PD loops) or lqr (LQR + Kalman filter)', check=_known_plugin),
    ParamSpec('stale_timeout', 0.05, 'realtime: no measured pose for this long (wall clock) makes the measurements '
              'stale', 's', bounds=(1e-4, 10.0), runtime=True),
    ParamSpec('stale_hold', 0.05, 'realtime: after the measurements went stale, hold the last command this long, '
              'then zero the current commands', 's', bounds=(0.0, 10.0), runtime=True),
    ParamSpec('max_future', 1.0, 'reject a measured pose stamped more than this ahead of the clock (at least 1000 '
              'periods)', 's', bounds=(0.0, 3600.0), runtime=True),
)


def specs(design=None, equilibrium=None) -> tuple[ParamSpec, ...]:
    """The controller's parameters; the gain and setpoint defaults come from the default run configuration's design."""
    d = component_defaults('controller')
    if design is None or equilibrium is None:
        cfg = node_defaults.run_config()
        spec = model_spec(cfg)
        design, equilibrium = build_design(cfg, spec), spec.equilibrium
    return (
        *SAFETY_SPECS,
        ParamSpec('bandwidth_hz', float(d['bandwidth_hz']), 'closed-loop natural frequency of every axis (design)',
                  'Hz', bounds=(0.1, 200.0), runtime=True),
        ParamSpec('damping', float(d['damping']), 'closed-loop damping ratio of every axis (design)', '',
                  bounds=(0.05, 5.0), runtime=True),
        ParamSpec('kp', [float(v) for v in design.kp], 'proportional gains x, y, z (N/m), roll, pitch, yaw (N m/rad); '
                  'set both kp and kd to override the design', 'N/m, N m/rad', bounds=(-1e7, 1e7), length=6,
                  runtime=True),
        ParamSpec('kd', [float(v) for v in design.kd], 'derivative gains x, y, z (N s/m), roll, pitch, yaw '
                  '(N m s/rad)', 'N s/m, N m s/rad', bounds=(0.0, 1e6), length=6, runtime=True),
        ParamSpec('setpoint', [float(v) for v in equilibrium], 'demanded pose x, y, z (m), roll, pitch, '
                  'yaw (rad), rig frame; applied at the next step (time-stamped setpoints: the setpoint topic)',
                  'm, rad', bounds=(-1.0, 1.0), length=6, runtime=True),
        ParamSpec('wait_for_driver', False, 'hold the first period until the experiment driver\'s first '
                  'setpoint has arrived (the launcher sets it when it runs an experiment)'),
    )


class ControllerNode(GraphNode):
    follows_reset = True

    def __init__(self, **kwargs) -> None:
        self.cfg = node_defaults.run_config()
        self.spec = model_spec(self.cfg)
        super().__init__(topics.CONTROLLER, specs(build_design(self.cfg, self.spec), self.spec.equilibrium),
                         validate_all=self._check_gains, **kwargs)
        v = self.params.values
        self.cfg = self.node_config('controller', {'bandwidth_hz': v['bandwidth_hz'], 'damping': v['damping']})
        self.spec = model_spec(self.cfg)
        self.plugin = self.params['controller']
        if self.plugin == controllers.DEFAULT:
            self.controller = build_controller(self.cfg, self.spec, self._design(v))
        else:
            self.controller = controllers.build(self.plugin, self.cfg, self.spec, f'node {self.get_name()}')
            table = getattr(self.controller.design, 'table', str)()
            self.get_logger().info(f'controller plugin {self.plugin}: {table}')
        self.health.values['controller'] = self.plugin
        stream = self.stream_qos()
        self.cmd_pub = self.create_chain_publisher(JointState, topics.CURRENT_COMMAND, stream)
        self.demand_pub = self.create_publisher(WrenchStamped, topics.WRENCH_DEMAND, stream)
        self.estimate_pub = self.create_chain_publisher(WrenchStamped, topics.WRENCH_ESTIMATE, stream, sampled=True)
        self.create_chain_subscription(PoseWithCovarianceStamped, topics.MEASURED_POSE, self.on_measurement,
                                       self.input_qos())
        self.create_chain_subscription(Header, topics.SENSOR_NO_SAMPLE, self.on_no_sample, self.input_qos())
        self.create_subscription(Float64, topics.CURRENT_LIMIT, self.on_limit, qos.EVENTS)
        self.guard(topics.MEASURED_POSE, topics.LASER_SENSOR, topics.RIG_NODE)
        self.guard(topics.SENSOR_NO_SAMPLE, topics.LASER_SENSOR, topics.RIG_NODE)
        self.create_subscription(PoseStamped, topics.SETPOINT, self.on_setpoint, qos.COMMANDS)
        self.setpoints = 0
        self._setpoint_log: list[tuple[object, float]] = []  #: every setpoint command taken, in arrival order
        self._held: list = []  # lockstep: periods that arrived before the driver's first setpoint
        self._last_ns: int | None = None  #: stamp of the last control step
        self._last_pub_ns: int | None = None  #: stamp of the last command published
        self._last_wall: float | None = None
        self.period = Window()
        self.period_error = Window()  #: |wall period - dt| of the control steps (jitter), s
        self._t = 0.0
        self.coils = topics.coil_names(self.cfg)
        self._last_cmd: list[float] = [0.0] * len(self.coils)
        self._last_meas_wall: float | None = None  #: monotonic time of the last good measurement (realtime)
        self._stale = ''  #: '' | 'holding' | 'zeroed'
        self._next_stale_pub = 0.0
        self.stale_detection = Window()  #: s from the last good measurement to the stale decision

    # -- parameters -----------------------------------------------------------------------------------------
    def _design(self, values: dict, gains: dict | None = None):
        """The PD design for these parameter values (explicit kp, kd when they differ from the formula's)."""
        return build_design(self.cfg, self.spec, gains=gains if gains is not None else self._gains_from(values),
                            bandwidth_hz=values['bandwidth_hz'], damping=values['damping'])

    def _gains_from(self, values: dict) -> dict | None:
        """None: use the design formula (bandwidth, damping); else explicit kp, kd."""
        design = build_design(self.cfg, self.spec, bandwidth_hz=values['bandwidth_hz'], damping=values['damping'])
        if np.allclose(values['kp'], design.kp, rtol=0, atol=0) and np.allclose(values['kd'], design.kd, rtol=0,
                                                                                 atol=0):
            return None
        return {'kp': list(values['kp']), 'kd': list(values['kd'])}

    def _check_gains(self, values: dict) -> str | None:
        try:
            self._design(values)
        except MsbsError as exc:
            return str(exc)
        return None

    def on_params_changed(self, changed: dict) -> None:
        v = self.params.values
        if self.plugin != controllers.DEFAULT:
            if {'bandwidth_hz', 'damping', 'kp', 'kd'} & set(changed):
                self.get_logger().warning(f'gain parameters stored but unused: controller plugin {self.plugin}')
        elif {'bandwidth_hz', 'damping'} & set(changed) and not {'kp', 'kd'} & set(changed):
            design = build_design(self.cfg, self.spec, bandwidth_hz=v['bandwidth_hz'], damping=v['damping'])
            self.controller.set_design(design)
            self.get_logger().info(f'redesigned for {v["bandwidth_hz"]} Hz, damping {v["damping"]}:\n'
                                   f'{design.table()}')
        elif {'kp', 'kd'} & set(changed):
            design = self._design(v)
            self.controller.set_design(design)
            self.get_logger().info(f'gains set: kp {list(design.kp)}, kd {list(design.kd)}')
        if 'setpoint' in changed:
            self.controller.set_setpoint(np.array(v['setpoint']), self._t)

    def on_reset(self) -> None:
        """A new epoch: the law reset (filters, estimator, setpoint at the equilibrium) with the setpoint schedule
        queued again, no command yet, the stale-measurement watchdog not armed, periods from 0."""
        self.controller.reset()
        for pose6, t_eff in self._setpoint_log:
            self.controller.set_setpoint(pose6, t_eff)
        self._held = []
        self._last_ns = self._last_pub_ns = self._last_wall = self._last_meas_wall = None
        self._t = 0.0
        self._last_cmd = [0.0] * len(self.coils)
        self._stale, self._next_stale_pub = '', 0.0

    # -- inputs ---------------------------------------------------------------------------------------------
    def on_setpoint(self, msg: PoseStamped) -> None:
        try:
            pose6 = cv.pose6_from_msg(msg, topics.SETPOINT)
            t_eff = self.core_time(cv.stamp_to_ns(msg.header.stamp))
            self.controller.set_setpoint(pose6, t_eff)
            self._setpoint_log.append((pose6, t_eff))
        except InputError as exc:
            self.reject('setpoints rejected', str(exc))
            return
        if self._last_ns is not None and t_eff < self._t - 1e-9:
            self.health.count('setpoints late')
        self.setpoints += 1
        held, self._held = self._held, []
        for ns, y in held:
            self.step(ns, y)

    def _out_of_sequence(self, ns: int) -> bool:
        """The cheap test first (a flood is refused before it is parsed): a stamp that is not the next period."""
        if self.params['wait_for_driver'] and self.setpoints == 0:
            return False  # held until the first setpoint; judged when replayed
        last = None if self._last_ns is None else self.period_of(self._last_ns)
        k = self.period_of(ns)
        if k is not None and self.in_sequence(last, k):
            return False
        self.health.count('measurements out of sequence')
        return True

    def on_measurement(self, msg: PoseWithCovarianceStamped) -> None:
        ns = cv.stamp_to_ns(msg.header.stamp)
        if self._out_of_sequence(ns):
            return
        pose = self.checked_input(topics.MEASURED_POSE, ns, 'measurements rejected',
                                  lambda: cv.pose_from_msg(msg.pose, topics.MEASURED_POSE))
        if pose is None:
            return
        position, q = pose
        if not self.lockstep:
            self._measurement_arrived()
        # position + quaternion as the core's sensor hands them out; the control law decodes them once
        self.step(ns, (*position.tolist(), *q.tolist()))

    # -- stale measurements (realtime) ----------------------------------------------------------------------
    def _measurement_arrived(self) -> None:
        now = time.monotonic()
        if self._stale:
            gap = now - (self._last_meas_wall or now)
            self.health.count('stale episodes recovered')
            self.get_logger().warning(f'measurements back after {gap * 1e3:.1f} ms: controlling again')
            self.health.set_level(WARN, f'measurements back after {gap * 1e3:.1f} ms')
            self._stale = ''
        self._last_meas_wall = now

    def poll(self) -> float:
        """Realtime watchdog on the measurements (see the module docstring); seconds until the next deadline."""
        if self.lockstep or self._last_meas_wall is None or self.paused:
            return 0.1
        p = self.params
        now = time.monotonic()
        age = now - self._last_meas_wall
        if age < p['stale_timeout']:
            return p['stale_timeout'] - age
        if not self._stale:
            self._stale = 'holding'
            self.stale_detection.add(age)
            self.health.count('stale episodes')
            self.health.values['stale detected after [ms]'] = f'{age * 1e3:.3f}'
            msg = (f'measurements stale: none on {topics.MEASURED_POSE} for {age * 1e3:.1f} ms (> stale_timeout '
                   f'{p["stale_timeout"] * 1e3:g} ms): holding the last command for {p["stale_hold"]:g} s')
            self.get_logger().error(msg)
            self.health.set_level(WARN, msg)
            self._next_stale_pub = now
        if self._stale == 'holding' and age >= p['stale_timeout'] + p['stale_hold']:
            self._stale = 'zeroed'
            self._last_cmd = [0.0] * len(self._last_cmd)
            msg = f'measurements stale for {age * 1e3:.1f} ms: current commands zeroed'
            self.get_logger().error(msg)
            self.health.values['commands zeroed after [ms]'] = f'{age * 1e3:.3f}'
            self.health.set_level(ERROR, msg)
        if now >= self._next_stale_pub:
            # keep the amplifier fed (its own watchdog is for a dead controller, not for a dead sensor), on the
            # periods that follow the last step
            self._last_pub_ns = max(self._last_pub_ns or 0, self._last_ns or 0) + self.dt_ns
            self.mark_departure(self.period_of(self._last_pub_ns))  # a held command, not the law's
            self.cmd_pub.publish(cv.currents_msg(self._last_pub_ns, self._last_cmd, names=self.coils))
            self.health.count('stale periods')
            self._next_stale_pub = max(self._next_stale_pub + self.dt, now)
        return max(0.0, self._next_stale_pub - time.monotonic())

    def on_pause_changed(self, paused: bool) -> None:
        if not paused and self._last_meas_wall is not None:
            self._last_meas_wall = time.monotonic()  # a pause is no sensor failure: the watchdog starts afresh

    def on_limit(self, msg: Float64) -> None:
        """The amplifiers' current limit (A): the allocation scales at it (one source: the amplifier)."""
        limit = float(msg.data)
        if not (math.isfinite(limit) and limit > 0):
            self.reject('current limits rejected', f'{topics.CURRENT_LIMIT}: {limit!r} is not a current limit')
            return
        if limit != self.controller.allocator.limit:
            self.get_logger().info(f'current limit {limit:g} A from the amplifiers: allocation follows')
            self.controller.allocator.limit = limit

    def on_no_sample(self, msg: Header) -> None:
        ns = cv.stamp_to_ns(msg.stamp)
        if self._out_of_sequence(ns):
            return
        problem = self.stamp_problem(topics.SENSOR_NO_SAMPLE, ns, self.params['max_future'])
        if problem:
            self.reject('measurements rejected', problem)
            return
        self.step(ns, None)

    # -- the control step -----------------------------------------------------------------------------------
    def step(self, ns: int, y: tuple | None) -> None:
        if self.params['wait_for_driver'] and self.setpoints == 0:
            self._held.append((ns, y))
            return
        k = self.period_of(ns)
        if not self.in_sequence(None if self._last_ns is None else self.period_of(self._last_ns), k):
            self.health.count('measurements out of sequence')  # a duplicate, a jump ahead or a stray: never used
            return
        self.count_skipped(None if self._last_ns is None else self.period_of(self._last_ns), k)
        t = self.core_time(ns)
        cmd, w, est = self.controller.step_tuple(t, y)
        self._last_cmd = list(cmd)
        if self._last_pub_ns is None or ns > self._last_pub_ns:  # (stale commands may have covered this period)
            self.cmd_pub.publish(cv.currents_msg(ns, cmd, names=self.coils))
            self._last_pub_ns = ns
        # the two wrench streams only while someone listens (each costs a message built and published per period)
        if self.demand_pub.get_subscription_count():
            self.demand_pub.publish(cv.wrench_stamped(ns, w))
        if self.estimate_pub.wanted():
            self.estimate_pub.publish(cv.wrench_stamped(ns, est))
        self._last_ns, self._t = ns, t
        self.health.count('steps')
        if y is None:
            self.health.count('steps without sample')
        if self.controller.allocator.saturated:
            self.health.count('saturated steps')
        wall = time.perf_counter()
        if self._last_wall is not None:
            self.period.add(wall - self._last_wall)
            self.period_error.add(abs(wall - self._last_wall - self.dt))
        self._last_wall = wall

    def update_health(self) -> None:
        h = self.health
        h.values['setpoint'] = ' '.join(f'{v:.6g}' for v in self.controller.setpoint)
        h.values['setpoint commands'] = str(self.setpoints)
        if len(self.period) > 1 and not self.lockstep:
            p = self.period.values()
            h.values['control rate [Hz]'] = f'{1.0 / p.mean():.2f}'
            h.values.update(self.period.summary('period', 1e3, 'ms'))
            h.values.update(self.period_error.summary('period jitter', 1e3, 'ms'))
        if self._stale == 'zeroed':
            h.set_level(ERROR, 'measurements stale: current commands zeroed')
        elif self._stale == 'holding':
            h.set_level(WARN, 'measurements stale: holding the last command')
        else:
            self.finish_health('controlling' if h.counters['steps'] else 'waiting for measurements')
        if self._last_ns is not None:
            h.values['last stamp [s]'] = f'{self._last_ns * 1e-9:.6f}'


def main(args=None) -> int:
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
