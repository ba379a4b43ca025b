"""controller node: msbs_core.sim.controller.PDController (six PD loops, allocation, Eq. 13 estimate) behind ROS.

Steps once per measured pose (and, in lockstep, once per "no sample" period announced by the sensor), at the
time of the message's stamp; publishes the eight current commands, the wrench demand and the estimated external
wrench, all stamped with the period.  Setpoints arrive as time-stamped commands on /msbs/controller/setpoint
(applied by the first step at or after their stamp) or as the run-time parameter ``setpoint`` (applied at the
next step).  Gains ``kp``/``kd`` and the design targets ``bandwidth_hz``/``damping`` are run-time parameters: a
change is checked with the core's margin analysis and refused, with the failing margin as the reason, if the
loop would be unstable.
"""
from __future__ import annotations

import time

import numpy as np
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, WrenchStamped
from msbs_core.errors import InputError, MsbsError
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from msbs_ros import conversions as cv
from msbs_ros import interfaces, qos
from msbs_ros.core_config import ControllerFactory, component_defaults
from msbs_ros.diagnostics import OK, WARN, Window
from msbs_ros.nodes.base import GraphNode, run_node
from msbs_ros.params import ParamSpec


def specs(factory: ControllerFactory) -> tuple[ParamSpec, ...]:
    d = component_defaults('controller')
    design = factory.design(None)
    return (
        ParamSpec('bandwidth_hz', float(d['bandwidth_hz']), 'closed-loop natural frequency of every axis (design)',
                  'Hz', bounds=(0.1, 200.0), runtime=True),
        ParamSpec('damping', float(d['damping']), 'closed-loop damping ratio of every axis (design)', '',
                  bounds=(0.05, 5.0), runtime=True),
        ParamSpec('kp', [float(v) for v in design.kp], 'proportional gains x, y, z (N/m), roll, pitch, yaw (N m/rad); '
                  'set both kp and kd to override the design', 'N/m, N m/rad', bounds=(-1e7, 1e7), length=6,
                  runtime=True),
        ParamSpec('kd', [float(v) for v in design.kd], 'derivative gains x, y, z (N s/m), roll, pitch, yaw '
                  '(N m s/rad)', 'N s/m, N m s/rad', bounds=(0.0, 1e6), length=6, runtime=True),
        ParamSpec('setpoint', [float(v) for v in factory.equilibrium], 'demanded pose x, y, z (m), roll, pitch, '
                  'yaw (rad), rig frame; applied at the next step (time-stamped setpoints: the setpoint topic)',
                  'm, rad', bounds=(-1.0, 1.0), length=6, runtime=True),
        ParamSpec('wait_for_driver', False, 'lockstep: hold the first period until the experiment driver\'s first '
                  'setpoint has arrived (the launcher sets it when it runs an experiment)'),
    )


class ControllerNode(GraphNode):
    def __init__(self) -> None:
        self.factory = ControllerFactory()
        super().__init__(interfaces.CONTROLLER, specs(self.factory), validate_all=self._check_gains)
        self.controller = self.factory.controller(self._gains_from(self.params.values))
        stream = self.stream_qos()
        self.cmd_pub = self.create_publisher(JointState, interfaces.CURRENT_COMMAND, stream)
        self.demand_pub = self.create_publisher(WrenchStamped, interfaces.WRENCH_DEMAND, stream)
        self.estimate_pub = self.create_publisher(WrenchStamped, interfaces.WRENCH_ESTIMATE, stream)
        self.create_subscription(PoseWithCovarianceStamped, interfaces.MEASURED_POSE, self.on_measurement, stream)
        if self.lockstep:
            self.create_subscription(Header, interfaces.SENSOR_NO_SAMPLE, self.on_no_sample, stream)
        self.create_subscription(PoseStamped, interfaces.SETPOINT, self.on_setpoint, qos.COMMANDS)
        self.setpoints = 0
        self._held: list = []  # lockstep: periods that arrived before the driver's first setpoint
        self._last_ns: int | None = None
        self._last_wall: float | None = None
        self.period = Window()
        self.period_error = Window()  #: |wall period - dt| of the control steps (jitter), s
        self._t = 0.0

    # -- parameters -----------------------------------------------------------------------------------------
    def _gains_from(self, values: dict) -> dict | None:
        """None: use the design formula (bandwidth, damping); else explicit kp, kd."""
        design = self.factory.design(None, values['bandwidth_hz'], values['damping'])
        if np.allclose(values['kp'], design.kp, rtol=0, atol=0) and np.allclose(values['kd'], design.kd, rtol=0,
                                                                                 atol=0):
            return None
        return {'kp': list(values['kp']), 'kd': list(values['kd'])}

    def _check_gains(self, values: dict) -> str | None:
        try:
            self.factory.design(self._gains_from(values) if hasattr(self, 'controller') else None,
                                values['bandwidth_hz'], values['damping'])
        except MsbsError as exc:
            return str(exc)
        return None

    def on_params_changed(self, changed: dict) -> None:
        v = self.params.values
        if {'bandwidth_hz', 'damping'} & set(changed) and not {'kp', 'kd'} & set(changed):
            design = self.factory.design(None, v['bandwidth_hz'], v['damping'])
            self.factory.apply_design(self.controller, design)
            self.get_logger().info(f'redesigned for {v["bandwidth_hz"]} Hz, damping {v["damping"]}:\n'
                                   f'{design.table()}')
        elif {'kp', 'kd'} & set(changed):
            design = self.factory.design(self._gains_from(v), v['bandwidth_hz'], v['damping'])
            self.factory.apply_design(self.controller, design)
            self.get_logger().info(f'gains set: kp {list(design.kp)}, kd {list(design.kd)}')
        if 'setpoint' in changed:
            self.controller.set_setpoint(np.array(v['setpoint']), self._t)

    # -- inputs ---------------------------------------------------------------------------------------------
    def on_setpoint(self, msg: PoseStamped) -> None:
        try:
            pose6 = cv.pose6_from_msg(msg, interfaces.SETPOINT)
            t_eff = self.core_time(cv.stamp_to_ns(msg.header.stamp))
            self.controller.set_setpoint(pose6, t_eff)
        except InputError as exc:
            self.health.count('setpoints rejected')
            self.health.set_level(WARN, str(exc))
            return
        if self._last_ns is not None and t_eff < self._t - 1e-9:
            self.health.count('setpoints late')
        self.setpoints += 1
        held, self._held = self._held, []
        for ns, y in held:
            self.step(ns, y)

    def on_measurement(self, msg: PoseWithCovarianceStamped) -> None:
        try:
            y = cv.pose6_from_msg(msg, interfaces.MEASURED_POSE)
        except InputError as exc:
            self.health.count('measurements rejected')
            self.health.set_level(WARN, str(exc))
            return
        self.step(cv.stamp_to_ns(msg.header.stamp), tuple(y.tolist()))

    def on_no_sample(self, msg: Header) -> None:
        self.step(cv.stamp_to_ns(msg.stamp), None)

    # -- the control step -----------------------------------------------------------------------------------
    def step(self, ns: int, y: tuple | None) -> None:
        if self.lockstep and self.params['wait_for_driver'] and self.setpoints == 0:
            self._held.append((ns, y))
            return
        if self._last_ns is not None and ns <= self._last_ns:
            self.health.count('measurements out of order')
            return
        t = self.core_time(ns)
        cmd, w, est = self.controller.step_tuple(t, y)
        self.cmd_pub.publish(cv.currents_msg(ns, cmd))
        self.demand_pub.publish(cv.wrench_stamped(ns, w))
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
        if h.level != WARN:
            h.set_level(OK, 'controlling' if h.counters['steps'] else 'waiting for measurements')


def main(args=None) -> int:
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
