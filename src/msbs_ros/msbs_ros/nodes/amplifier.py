"""amplifier node: msbs_core.components.amplifier.Amplifier behind ROS topics, with the watchdog a real amplifier has.

Subscribes the controller's current commands, steps the amplifier once per command (transport delay in whole
periods, exact ZOH of the L/R lag, saturation) and publishes the actual coil currents with the command's stamp
(the period they are held over).  Event-driven in both time modes: the amplifier is the last link of the chain
before the plant, so its period is the controller's.

Safety (realtime): if no command arrives for ``watchdog_timeout`` (the controller died or hangs), the watchdog
(:class:`msbs_core.components.watchdog.CommandWatchdog`) ramps every current command linearly from the last one to
zero over ``ramp_time``, stepping the amplifier and publishing the currents every control period on its own, and
reports ERROR on /diagnostics with the measured detection and ramp times.  A command that is non-finite, has the
wrong number of coils, or is stamped more than ``max_future`` ahead / ``max_age`` behind this node's clock is
rejected and counted; nothing non-finite is ever stepped or published.  (Lockstep: a dead controller stops
simulated time, so nothing can fall; the launcher names the dead node.)

Lockstep pipelining: with a transport delay of n >= 1 periods the currents of period k + n follow from the
command of period k alone, so on that command the node publishes them at once (stamped k + n; the very first
command also releases periods 0..n-1), and the plant can integrate period k + n while the rest of the chain
works on later periods.  Same messages and stamps as without pipelining, earlier.
"""
from __future__ import annotations

import time

import numpy as np
from msbs_core.components.watchdog import CommandWatchdog
from msbs_core.errors import InputError
from msbs_core.sim.builders import build_amplifier
from sensor_msgs.msg import JointState

from msbs_ros import conversions as cv
from msbs_ros import topics
from msbs_ros.diagnostics import ERROR, OK, WARN
from msbs_ros.node_defaults import component_defaults
from msbs_ros.nodes.base import GraphNode, run_node
from msbs_ros.params import ParamSpec

#: a current below this is "zero" for the ramp-time figure (A)
ZERO_CURRENT = 1e-3

SAFETY_SPECS = (
    ParamSpec('watchdog_timeout', 0.05, 'realtime: no current command for this long trips the watchdog', 's',
              bounds=(1e-3, 10.0)),
    ParamSpec('ramp_time', 0.05, 'after the watchdog trips, ramp the current commands linearly to zero over this '
              'long (0: at once)', 's', bounds=(0.0, 10.0)),
    ParamSpec('max_future', 0.005, 'reject a command stamped more than this ahead of the node\'s clock (lockstep: '
              'at least 1000 periods)', 's', bounds=(0.0, 3600.0), runtime=True),
    ParamSpec('max_age', 0.1, 'realtime: reject a command stamped more than this behind the node\'s clock', 's',
              bounds=(1e-3, 3600.0), runtime=True),
)


def specs() -> tuple[ParamSpec, ...]:
    d = component_defaults('amplifier')
    return (
        ParamSpec('delay', d['delay'], 'transport delay of the amplifiers (rounded to whole periods)', 's',
                  bounds=(0.0, 0.1)),
        ParamSpec('tau', d['tau'], 'first-order current lag (L/R under current control); 0 = none', 's',
                  bounds=(0.0, 1.0)),
        ParamSpec('limit', d['limit'], 'current limit of every coil', 'A', bounds=(1e-3, 1000.0), runtime=True),
        *SAFETY_SPECS,
    )


class AmplifierNode(GraphNode):
    def __init__(self) -> None:
        super().__init__(topics.AMPLIFIER, specs())
        p = self.params
        self.amplifier = build_amplifier(self.node_config('amplifier', {k: p[k] for k in ('delay', 'tau', 'limit')}))
        self.pub = self.create_publisher(JointState, topics.COIL_CURRENTS, self.stream_qos())
        self.sub = self.create_subscription(JointState, topics.CURRENT_COMMAND, self.on_command,
                                            self.stream_qos())
        self.health.values['delay periods'] = str(self.amplifier.delay_periods)
        self.watchdog = CommandWatchdog(p['watchdog_timeout'], p['ramp_time'])
        self._next_ramp = 0.0
        self._rejected_since_report = 0
        self._zero_reported = False
        self._next_ns = None

    def on_params_changed(self, changed: dict) -> None:
        if 'limit' in changed:
            self.amplifier.limit = float(changed['limit'])

    def _reject(self, counter: str, reason: str) -> None:
        self.health.count('commands rejected')
        self.health.count(counter)
        self._rejected_since_report += 1
        if self.health.counters['commands rejected'] <= 3:
            self.get_logger().warning(f'command rejected: {reason}')
        self.health.set_level(WARN, reason)

    def on_command(self, msg: JointState) -> None:
        ns = cv.stamp_to_ns(msg.header.stamp)
        try:
            u = cv.currents_from_msg(msg, topics.CURRENT_COMMAND)
        except InputError as exc:
            self._reject('commands malformed', str(exc))
            return
        now = self.now_ns()
        ahead = max(self.params['max_future'], 1000 * self.dt) if self.lockstep else self.params['max_future']
        if (ns - now) * 1e-9 > ahead:
            self._reject('commands from the future', f'{topics.CURRENT_COMMAND}: stamp {(ns - now) * 1e-9:.6g} s '
                         f'ahead of the clock; expected at most {ahead:g} s')
            return
        if not self.lockstep and (now - ns) * 1e-9 > self.params['max_age']:
            self._reject('commands from the past', f'{topics.CURRENT_COMMAND}: stamp {(now - ns) * 1e-9:.6g} s '
                         f'old; expected at most max_age = {self.params["max_age"]:g} s')
            return
        if not self.lockstep:
            wall = time.monotonic()
            if self.watchdog.tripped_at is not None:
                self.health.count('watchdog recoveries')
                self.get_logger().warning('current commands back: watchdog re-armed')
            self.watchdog.feed(wall, u.tolist())
            self._zero_reported = False
        if self.lockstep and self.amplifier.delay_periods >= 1:
            # pipelined: the transport delay makes the next periods' currents known now; publish them at once
            amp = self.amplifier
            amp.push(u.tolist())
            if self._next_ns is None:
                self._next_ns = ns
            while amp.known_ahead:
                self.pub.publish(cv.currents_msg(self._next_ns, amp.advance()))
                self._next_ns += self._dt_ns
        else:
            i = self.amplifier.step_list(u.tolist())
            self.pub.publish(cv.currents_msg(ns, i))
        self.health.count('commands')
        if max(abs(v) for v in u) > self.amplifier.limit:
            self.health.count('saturated periods')

    def poll(self) -> float:
        """Realtime watchdog (see the module docstring); seconds until the next deadline."""
        if self.lockstep or self.watchdog.last_feed is None:
            return 0.1
        now = time.monotonic()
        wd = self.watchdog
        if not wd.expired(now):
            return max(0.0, wd.deadline() - now)
        first = wd.tripped_at is None
        u = wd.output(now)
        if first:
            silent = now - wd.last_feed
            self.health.count('watchdog trips')
            self.health.values['watchdog detection [ms]'] = f'{silent * 1e3:.3f}'
            msg = (f'no current command for {silent * 1e3:.1f} ms (> watchdog_timeout '
                   f'{wd.timeout * 1e3:g} ms): ramping every current to zero over {wd.ramp_time:g} s')
            self.get_logger().error(msg)
            self.health.set_level(ERROR, msg)
            self._next_ramp = now
        if now >= self._next_ramp:
            i = self.amplifier.step_list(u)
            self.pub.publish(cv.currents_msg(self.now_ns(), i))
            self.health.count('watchdog periods')
            if not self._zero_reported and max(abs(v) for v in i) < ZERO_CURRENT:
                self._zero_reported = True
                took = now - wd.tripped_at
                self.health.values['currents zero after trip [ms]'] = f'{took * 1e3:.3f}'
                self.get_logger().error(f'watchdog: every current below {ZERO_CURRENT * 1e3:g} mA {took * 1e3:.1f} ms '
                                        'after the trip')
            self._next_ramp = max(self._next_ramp + self.dt, now)
        return max(0.0, self._next_ramp - time.monotonic())

    def update_health(self) -> None:
        i = self.amplifier.currents
        h = self.health
        h.values['max |current| [A]'] = f'{float(np.max(np.abs(i))):.6g}'
        if self.watchdog.tripped_at is not None:
            h.set_level(ERROR, 'watchdog tripped: no current commands; currents ramped to zero')
        elif self._rejected_since_report:
            h.set_level(WARN, f'{self._rejected_since_report} bad commands rejected since the last report')
        else:
            h.set_level(OK, 'running' if h.counters['commands'] else 'waiting for commands')
        self._rejected_since_report = 0


def main(args=None) -> int:
    return run_node(AmplifierNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
