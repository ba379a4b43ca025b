"""The rig node's realtime schedule: each period at its deadline with the newest command.

Period k runs at wall time start + (k + 1) dt (the node's :class:`~msbs_ros.nodes.schedule.PeriodSchedule`) with
the newest command that has arrived: its own (deadline met) or an older one (missed, counted; the first miss's t
reported).  The amplifiers' watchdog sits in between: no command for ``watchdog_timeout`` ramps every current to
zero over ``ramp_time`` (one ERROR line, the detection time in /diagnostics); a command after that recovers.  The
first ``preflight`` seconds of periods after the first command and :data:`PREFLIGHT_SETTLE` more are judged
(:mod:`msbs_ros.nodes.preflight`, a budget of one period: reading -> command); a failed preflight deactivates the rig
and ends the node with exit 2 unless ``force``.
"""
from __future__ import annotations

import time

from msbs_core.components.watchdog import CommandWatchdog

from msbs_ros.diagnostics import ERROR
from msbs_ros.nodes.base import IDLE_POLL, conclude_preflight
from msbs_ros.nodes.preflight import Preflight

#: periods after the first command before the preflight judges: the rig runs from its activation, so a controller
#: that held its measurements until the experiment driver's first setpoint answers them in one burst, each late by
#: the time it held them (a start-up effect, not the machine's round trip; the plant node's warm-up is the same idea)
PREFLIGHT_SETTLE = 20


class RealtimeRig:
    """The realtime periods of ``node`` (a :class:`~msbs_ros.hardware.node.RigNode`: its ``k``, ``periods``,
    ``life``, ``held``, ``period()`` and ``publish_reading()``)."""

    def __init__(self, node, watchdog: CommandWatchdog) -> None:
        self.node = node
        self.watchdog = watchdog
        self.latest: list[float] | None = None  #: the newest command (A)
        self.latest_k = -1  #: its period
        self.latest_arrived = 0.0  #: when it came (monotonic s)
        #: judged from the period after the first command's (the budget: one period, reading -> command)
        self.preflight: Preflight | None = None

    def command(self, k: int, u: list[float]) -> None:
        """The command of period ``k`` arrived: the newest from now on (an older one is counted and dropped)."""
        node = self.node
        if k <= self.latest_k:
            node.health.count('commands out of order')
            return
        node.count_skipped(self.latest_k if self.latest_k >= 0 else None, k)
        if self.watchdog.tripped_at is not None:
            node.health.count('watchdog recoveries')
        arrived = time.monotonic()
        self.watchdog.feed(arrived, u)
        self.latest, self.latest_k, self.latest_arrived = u, k, arrived
        p = node.params
        if self.preflight is None and p['preflight'] > 0 and node.started:
            n = max(1, round(p['preflight'] / node.dt))
            first = max(k, node.k) + 1 + PREFLIGHT_SETTLE
            self.preflight = Preflight(first, first + n, node.dt, p['preflight_slack'], chain_periods=1)
        elif k < node.k and self.preflight is not None and self.preflight.active(k):
            self.preflight.answered_late(arrived - node.periods.ticker.due(k + 1))  # its period held the one before

    def poll(self) -> float:
        """Run every period whose deadline has passed (whole periods, drift-free); seconds to the next one."""
        node = self.node
        periods = node.periods
        periods.catch_up(node.k, time.monotonic())
        burst = 0  # at most max_catch_up + 1 periods before the executor's next turn (commands, timers)
        while node.exit_code is None and periods.due(node.k, time.monotonic()) and burst <= periods.max_catch_up:
            if node.life.state.value != 'active':
                return node.dt
            self._period(time.monotonic())  # period k; node.k advances
            burst += 1
        pf = self.preflight
        if pf is not None and not pf.done and (node.k >= pf.end or pf.failed_already()):
            # its periods are done, or its verdict known early: refused, the currents ramp to zero (deactivate)
            conclude_preflight(node, self.preflight, node.trigger_deactivate)
            if node.exit_code is not None:
                return IDLE_POLL
        return periods.wait(node.k, time.monotonic())

    def _in_preflight(self) -> bool:
        k = self.node.k
        return self.preflight is not None and self.preflight.active(k) and not self.preflight.failed_already()

    def _period(self, now: float) -> None:
        node = self.node
        t, periods = node.k * node.dt, node.periods
        met = self.latest_k == node.k
        if met:
            periods.deadlines.met += 1
        else:
            periods.deadlines.miss(t if self.latest is not None else None)
        if self._in_preflight():
            self.preflight.add(self.latest_arrived - periods.ticker.due(node.k + 1) if met else None)
        wd = self.watchdog
        if wd.last_feed is None:
            u = node.held
        else:
            first = wd.expired(now) and wd.tripped_at is None
            u = wd.output(now)
            if first:
                msg = (f'no current command for {(now - wd.last_feed) * 1e3:.1f} ms (> watchdog_timeout '
                       f'{wd.timeout * 1e3:g} ms): ramping every current to zero over {wd.ramp_time:g} s')
                node.health.count('watchdog trips')
                node.health.values['watchdog detection [ms]'] = f'{(now - wd.last_feed) * 1e3:.3f}'
                node.get_logger().error(msg)
                node.health.set_level(ERROR, msg)
        node.period(t, node.period_ns(t), u)
        node.publish_reading(node.life.read(node.k * node.dt), node.period_ns(node.k * node.dt))
