"""The realtime preflight: can this machine carry the chain's round trip inside the rig's budget?

The first ``preflight`` seconds (plant parameter, default 1 s) of a realtime run's schedule are judged: each
period's currents against its deadline, start + (k + 1) dt (lateness = arrival - deadline; a period whose
currents missed it is held, as always in realtime, and counted bad).  The chain is pipelined (the sensor's
sample latency, the amplifier's transport delay): the currents of period j answer the pose published
``budget`` periods before their deadline, so

    round trip (pose published -> its currents back)  =  budget x dt + lateness

and the rig holds its deadlines when the round trip's p99 fits in the budget: at most 1 % of the periods have a
lateness above -slack or were never answered (the verdict depends on the lateness alone; a preflight that has
more bad periods than that ends at once).  The budget in periods, for the figures: 1 + the laser sensor's latency +
the amplifier's delay as their /diagnostics report them, else read from the stamps (the largest lead of the
currents over the waiting period).  Pure bookkeeping: no ROS here (its parameters: ``nodes/base.py``
``preflight_specs``, for both nodes that run a rig's schedule).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Preflight:
    """Lateness and lead of each period's currents through the preflight periods [first, end)."""

    first: int  #: first period of the preflight
    end: int  #: first period after it
    dt: float  #: s per period
    slack: float = 0.0  #: s the currents must arrive before their deadline (p99) to pass
    lateness: list[float] = field(default_factory=list)  #: s per integrated period, arrival - deadline
    held: int = 0  #: periods whose currents missed the deadline (held: the newest currents applied instead)
    lead: int = 0  #: the largest stamp lead (currents' period - the period waiting) seen
    done: bool = False  #: judged (once per launch: a reset does not repeat it)
    #: the budget in periods as the chain's nodes report it (1 + the sensor's latency + the amplifier's delay, in
    #: periods); None: read from the stamps' lead
    chain_periods: int | None = None

    def active(self, k: int) -> bool:
        return not self.done and self.first <= k < self.end

    def answered_late(self, lateness: float) -> None:
        """The currents of a held period came after all, ``lateness`` s after its deadline."""
        if self.held > 0:
            self.held -= 1
            self.lateness.append(lateness)

    def add(self, lateness: float | None) -> None:
        """One period: its currents' lateness (s), or None when they missed the deadline and were held."""
        if lateness is None:
            self.held += 1
        else:
            self.lateness.append(lateness)

    @property
    def budget_periods(self) -> int:
        return self.chain_periods if self.chain_periods is not None else self.lead + 1

    def figures(self) -> dict[str, float]:
        """p50/p99 of the round trip, the budget (s), late and held periods, periods judged."""
        # a held period's currents came a period late at least (a later period's overtook them) or never
        late = np.asarray([*self.lateness, *[self.dt] * self.held]) if self.lateness or self.held else np.zeros(1)
        budget = self.budget_periods * self.dt
        return {'round trip p50': budget + float(np.percentile(late, 50)),
                'round trip p99': budget + float(np.percentile(late, 99)),
                'budget': budget, 'late': int(np.sum(late > 0.0)),
                'periods': len(self.lateness) + self.held}

    def bad(self) -> int:
        """Periods whose currents came later than ``slack`` before their deadline, or never (held)."""
        return int(np.sum(np.asarray(self.lateness) > -self.slack)) + self.held

    def passed(self) -> bool:
        """The round trip's p99 fits the budget with ``slack`` to spare: at most 1 % of the periods bad."""
        return self.bad() <= 0.01 * max(len(self.lateness) + self.held, 1)

    def failed_already(self) -> bool:
        """More than 1 % of all the preflight's periods are bad before its end: the verdict is known."""
        return self.bad() > 0.01 * (self.end - self.first)

    def verdict(self, force: bool = False) -> str:
        """One line: the figures and, when the round trip does not fit, what to do instead (``force``: that the
        run goes on anyway)."""
        f = self.figures()
        n = self.budget_periods
        figures = (f'round trip p50 {f["round trip p50"] * 1e3:.2f} ms, p99 {f["round trip p99"] * 1e3:.2f} ms; '
                   f'budget {f["budget"] * 1e3:.2f} ms ({n} period{"s" * (n != 1)} of {self.dt * 1e3:g} ms'
                   + (f', {self.slack * 1e3:g} ms slack asked' if self.slack else '') + f'); {f["late"]} of '
                   f'{f["periods"]} periods late')
        if self.passed():
            return f'realtime preflight passed: {figures}'
        if force:
            return f'realtime preflight failed: {figures}; running on (force): expect missed deadlines'
        return (f'realtime preflight: this machine cannot hold the rig\'s deadlines now: {figures}; run paced '
                'lockstep instead (--mode lockstep --rtf 1), on a quieter or faster machine, or realtime anyway '
                'with --force')

    def values(self) -> dict[str, str]:
        """The figures for /diagnostics."""
        f = self.figures()
        return {'preflight round trip p50 [ms]': f'{f["round trip p50"] * 1e3:.3f}',
                'preflight round trip p99 [ms]': f'{f["round trip p99"] * 1e3:.3f}',
                'preflight budget [ms]': f'{f["budget"] * 1e3:.3f}',
                'preflight periods late': str(f['late']),
                'preflight periods': str(f['periods'])}
