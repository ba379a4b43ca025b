"""amplifier node: msbs_core.sim.amplifier.Amplifier behind ROS topics.

Subscribes the controller's current commands, steps the amplifier once per command (transport delay in whole
periods, exact ZOH of the L/R lag, saturation) and publishes the actual coil currents with the command's stamp
(the period they are held over).  Event-driven in both time modes: the amplifier is the last link of the chain
before the plant, so its period is the controller's.
"""
from __future__ import annotations

import numpy as np
from msbs_core.errors import InputError
from sensor_msgs.msg import JointState

from msbs_ros import conversions as cv
from msbs_ros import interfaces
from msbs_ros.core_config import component_defaults, simulation
from msbs_ros.diagnostics import OK, WARN
from msbs_ros.nodes.base import GraphNode, run_node
from msbs_ros.params import ParamSpec


def specs() -> tuple[ParamSpec, ...]:
    d = component_defaults('amplifier')
    return (
        ParamSpec('delay', d['delay'], 'transport delay of the amplifiers (rounded to whole periods)', 's',
                  bounds=(0.0, 0.1)),
        ParamSpec('tau', d['tau'], 'first-order current lag (L/R under current control); 0 = none', 's',
                  bounds=(0.0, 1.0)),
        ParamSpec('limit', d['limit'], 'current limit of every coil', 'A', bounds=(1e-3, 1000.0), runtime=True),
    )


class AmplifierNode(GraphNode):
    def __init__(self) -> None:
        super().__init__(interfaces.AMPLIFIER, specs())
        p = self.params
        self.amplifier = simulation('amplifier', {k: p[k] for k in ('delay', 'tau', 'limit')}).amplifier
        self.pub = self.create_publisher(JointState, interfaces.COIL_CURRENTS, self.stream_qos())
        self.sub = self.create_subscription(JointState, interfaces.CURRENT_COMMAND, self.on_command,
                                            self.stream_qos())
        self.health.values['delay periods'] = str(self.amplifier.delay_periods)

    def on_params_changed(self, changed: dict) -> None:
        if 'limit' in changed:
            self.amplifier.limit = float(changed['limit'])

    def on_command(self, msg: JointState) -> None:
        try:
            u = cv.currents_from_msg(msg, interfaces.CURRENT_COMMAND)
        except InputError as exc:
            self.health.count('commands rejected')
            self.health.set_level(WARN, str(exc))
            return
        i = self.amplifier.step_list(u.tolist())
        self.pub.publish(cv.currents_msg(cv.stamp_to_ns(msg.header.stamp), i))
        self.health.count('commands')
        if max(abs(v) for v in u) > self.amplifier.limit:
            self.health.count('saturated periods')

    def update_health(self) -> None:
        i = self.amplifier.currents
        self.health.values['max |current| [A]'] = f'{float(np.max(np.abs(i))):.6g}'
        if self.health.level != WARN:
            self.health.set_level(OK, 'running' if self.health.counters['commands'] else 'waiting for commands')


def main(args=None) -> int:
    return run_node(AmplifierNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
