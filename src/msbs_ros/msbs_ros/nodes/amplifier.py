"""amplifier node: msbs_core's Amplifier behind ROS topics, with the watchdog a real amplifier has.

On each current command (stamped t_k) it steps the amplifier (transport delay of n whole periods, exact ZOH of
the L/R lag, saturation) and publishes the currents of period k + n, which that command alone decides (the very
first command also releases periods 0..n-1).  A missing period (a command lost or skipped) is filled with the
previous command, as a DAC holds its output, so stamps and periods never slip.  Realtime watchdog: no command for
``watchdog_timeout`` ramps every current to zero over ``ramp_time`` and reports ERROR.
"""
from __future__ import annotations

import time

import numpy as np
from msbs_core.components.watchdog import CommandWatchdog
from msbs_core.sim.builders import build_amplifier
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from msbs_ros import conversions as cv
from msbs_ros import qos, topics
from msbs_ros.diagnostics import ERROR
from msbs_ros.node_defaults import component_defaults
from msbs_ros.nodes.base import GraphNode
from msbs_ros.nodes.spin import run_node
from msbs_ros.params import ParamSpec

#: a current below this is "zero" for the ramp-time figure (A)
ZERO_CURRENT = 1e-3
#: periods without a command after which the stamps restart from the next command instead of being filled
RESYNC = 20

SAFETY_SPECS = (
    ParamSpec('watchdog_timeout', 0.05, 'realtime: no current command for this long trips the watchdog', 's',
              bounds=(1e-3, 10.0)),
    ParamSpec('ramp_time', 0.05, 'after the watchdog trips, ramp the current commands linearly to zero over this '
              'long (0: at once)', 's', bounds=(0.0, 10.0)),
    ParamSpec('run_id', '', 'the launch\'s run id, carried in the currents\' frame_id so the plant trusts only them'),
    ParamSpec('max_future', 1.0, 'reject a command stamped more than this ahead of the clock (at least 1000 '
              'periods)', 's', bounds=(0.0, 3600.0), runtime=True),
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
    follows_reset = True

    def __init__(self, **kwargs) -> None:
        super().__init__(topics.AMPLIFIER, specs(), **kwargs)
        p = self.params
        cfg = self.node_config('amplifier', {k: p[k] for k in ('delay', 'tau', 'limit')})
        self.amplifier = build_amplifier(cfg)
        self.coils = topics.coil_names(cfg)
        self.pub = self.create_chain_publisher(JointState, topics.COIL_CURRENTS, self.stream_qos(), sampled=True)
        self.sub = self.create_chain_subscription(JointState, topics.CURRENT_COMMAND, self.on_command,
                                            self.input_qos())
        self.health.values['delay periods'] = str(self.amplifier.delay_periods)
        self.watchdog = CommandWatchdog(p['watchdog_timeout'], p['ramp_time'])
        self.guard(topics.CURRENT_COMMAND, topics.CONTROLLER)
        self._run_id = p['run_id']
        self._tag = topics.run_tag(self._run_id, 0)  #: frame_id of the currents (the plant trusts only its epoch's)
        self.limit_pub = self.create_publisher(Float64, topics.CURRENT_LIMIT, qos.EVENTS)
        self.limit_pub.publish(Float64(data=self.amplifier.limit))
        self._next_ramp = 0.0
        self._zero_reported = False
        self._next_ns: int | None = None  #: stamp of the next currents to publish
        self._last_k: int | None = None  #: period of the last command taken
        self._last_u: list[float] = [0.0] * len(self.coils)

    def on_reset(self) -> None:
        """A new epoch: zero currents, an empty delay line, a watchdog not yet armed, stamps from period 0."""
        p = self.params
        self.amplifier.reset()
        self.watchdog = CommandWatchdog(p['watchdog_timeout'], p['ramp_time'])
        self._next_ramp, self._zero_reported = 0.0, False
        self._next_ns = self._last_k = None
        self._last_u = [0.0] * len(self.coils)
        self._tag = topics.run_tag(self._run_id, self.epoch)

    def on_params_changed(self, changed: dict) -> None:
        if 'limit' in changed:
            self.amplifier.limit = float(changed['limit'])
            self.limit_pub.publish(Float64(data=self.amplifier.limit))  # the controller's allocation follows

    def on_command(self, msg: JointState) -> None:
        ns = cv.stamp_to_ns(msg.header.stamp)
        k = self.period_of(ns)
        if k is not None and not self.in_sequence(self._last_k, k):  # cheap test first: a flood is not parsed
            self.health.count('commands out of sequence')
            return
        u = self.checked_input(topics.CURRENT_COMMAND, ns, 'commands rejected',
                               lambda: cv.currents_list(msg, topics.CURRENT_COMMAND, self.coils))
        if u is None:
            return
        k = self.period_of(ns)
        if not self.in_sequence(self._last_k, k):
            self.health.count('commands out of sequence')  # a duplicate, a jump ahead or a stray: never used
            return
        tripped = self.watchdog.tripped_at is not None
        amp = self.amplifier
        gap = 0 if self._last_k is None else k - self._last_k - 1
        self.count_skipped(self._last_k, k)  # realtime: the run may part from lockstep from the first one on
        if self._last_k is None or gap > RESYNC or tripped:
            if self._last_k is not None:
                self.health.count('resyncs')  # after a long silence the stamps start again from this command
            self._next_ns = ns
        else:
            for _ in range(gap):  # periods without a command: the DAC holds the previous one
                self.health.count('commands missing (held)')
                self._push(self._last_u)
        self._last_k, self._last_u = k, u
        self._push(u)
        if not self.lockstep:
            if tripped:
                self.health.count('watchdog recoveries')
                self.get_logger().warning('current commands back: watchdog re-armed')
            self.watchdog.feed(time.monotonic(), u)
            self._zero_reported = False
        self.health.count('commands')
        if max(abs(v) for v in u) > amp.limit:
            self.health.count('saturated periods')

    def _push(self, u: list[float]) -> None:
        """One period's command into the delay line; publish every period's currents it makes known."""
        amp = self.amplifier
        amp.push(u)
        while amp.known_ahead:
            self.pub.publish(cv.currents_msg(self._next_ns, amp.advance(), self._tag, self.coils))
            self._next_ns += self.dt_ns

    def poll(self) -> float:
        """Realtime watchdog (see the module docstring); seconds until the next deadline."""
        if self.lockstep or self.watchdog.last_feed is None or self.paused:
            return 0.1  # paused: the output is held, as the plant holds the model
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
            i = self.amplifier.step_list(u)  # the ramp drives the coils directly, one period per dt
            self.mark_departure(self.period_of(self._next_ns))
            self.pub.publish(cv.currents_msg(self._next_ns, i, self._tag, self.coils))
            self._next_ns += self.dt_ns
            self.health.count('watchdog periods')
            if not self._zero_reported and max(abs(v) for v in i) < ZERO_CURRENT:
                self._zero_reported = True
                took = now - wd.tripped_at
                self.health.values['currents zero after trip [ms]'] = f'{took * 1e3:.3f}'
                self.get_logger().error(f'watchdog: every current below {ZERO_CURRENT * 1e3:g} mA {took * 1e3:.1f} ms '
                                        'after the trip')
            self._next_ramp = max(self._next_ramp + self.dt, now)
        return max(0.0, self._next_ramp - time.monotonic())

    def on_pause_changed(self, paused: bool) -> None:
        wd = self.watchdog
        if not paused and wd.last_feed is not None and wd.tripped_at is None:
            wd.last_feed = time.monotonic()  # a pause is no controller failure: the watchdog starts afresh

    def update_health(self) -> None:
        i = self.amplifier.currents
        h = self.health
        h.values['max |current| [A]'] = f'{float(np.max(np.abs(i))):.6g}'
        if self._last_k is not None:
            h.values['last stamp [s]'] = f'{self._last_k * self.dt:.6f}'
        if self.watchdog.tripped_at is not None:
            h.set_level(ERROR, 'watchdog tripped: no current commands; currents ramped to zero')
            return
        self.finish_health('running' if h.counters['commands'] else 'waiting for commands')


def main(args=None) -> int:
    return run_node(AmplifierNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
