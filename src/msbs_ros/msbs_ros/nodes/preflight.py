"""The realtime preflight: can this machine carry the chain's round trip inside the rig's budget?

A realtime run's first ``preflight`` seconds (plant parameter, default 1 s) run as paced lockstep: period k is
integrated at its realtime deadline, start + (k + 1) dt, or when its currents arrive if that is later (so nothing
is held and the run still equals lockstep).  Each period's currents are judged against the realtime deadline they
would have had: lateness = arrival - deadline.  The chain is pipelined (the sensor's sample latency, the
amplifier's transport delay): the currents of period j answer the pose published ``budget`` periods before their
deadline, so

    round trip (pose published -> its currents back)  =  budget x dt + lateness

and the rig holds its deadlines when the round trip's p99 fits in the budget (lateness p99 <= -slack).  The budget
in periods is read from the stamps: the newest currents that arrive while period k waits are those of period
k + budget - 1 (the largest lead seen).  Pure bookkeeping: no ROS here.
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
    held: int = 0  #: periods whose currents were overtaken on the way (held, counted as misses)
    lead: int = 0  #: the largest stamp lead (currents' period - the period waiting) seen
    done: bool = False  #: judged (once per launch: a reset does not repeat it)

    def active(self, k: int) -> bool:
        return not self.done and self.first <= k < self.end

    def arrived(self, stamp_k: int, waiting_k: int) -> None:
        self.lead = max(self.lead, stamp_k - waiting_k)

    def add(self, lateness: float) -> None:
        self.lateness.append(lateness)

    @property
    def budget_periods(self) -> int:
        return self.lead + 1

    def figures(self) -> dict[str, float]:
        """p50/p99 of the round trip, the budget (s), late and held periods, periods judged."""
        late = np.asarray(self.lateness) if self.lateness else np.zeros(1)
        budget = self.budget_periods * self.dt
        return {'round trip p50': budget + float(np.percentile(late, 50)),
                'round trip p99': budget + float(np.percentile(late, 99)),
                'budget': budget, 'late': int(np.sum(late > 0.0)) + self.held,
                'periods': len(self.lateness) + self.held}

    def passed(self) -> bool:
        f = self.figures()
        return f['round trip p99'] <= f['budget'] - self.slack and self.held <= 0.01 * max(f['periods'], 1)

    def verdict(self, force: bool = False) -> str:
        """One line: the figures and, when the round trip does not fit, what to do instead (``force``: that the
        run goes on anyway)."""
        f = self.figures()
        figures = (f'round trip p50 {f["round trip p50"] * 1e3:.2f} ms, p99 {f["round trip p99"] * 1e3:.2f} ms; '
                   f'budget {f["budget"] * 1e3:.2f} ms ({self.budget_periods} periods of {self.dt * 1e3:g} ms'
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
