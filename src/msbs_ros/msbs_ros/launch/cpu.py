"""CPU time of a launch's processes per simulated period, from the kernel's own accounting (``/proc/PID/stat``).

The supervisor samples every live child a few times a second and once more before it stops them; the plant's
"first period" log line marks the end of start-up.  Per process: (user + system CPU at the end of the run - at
the first period) / periods; start-up is the wall time from the launch to the first period.
"""
from __future__ import annotations

import os
import time
from collections.abc import Mapping

from msbs_ros.diagnostics import FIRST_PERIOD

__all__ = ['FIRST_PERIOD', 'CpuAccount', 'cpu_seconds']
_TICK = os.sysconf('SC_CLK_TCK') if hasattr(os, 'sysconf') else 100


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU s of process ``pid`` so far, or None if it is gone."""
    try:
        with open(f'/proc/{pid}/stat', 'rb') as f:
            fields = f.read().rsplit(b')', 1)[1].split()
    except (OSError, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / _TICK  # utime, stime (fields 14 and 15 of stat(5))


class CpuAccount:
    """CPU per process at the first period and at the end (``procs``: name -> Popen of the launch)."""

    def __init__(self) -> None:
        self.t0 = time.monotonic()
        self.last: dict[str, float] = {}
        self.at_start: dict[str, float] | None = None
        self.startup: float | None = None  #: s from the launch to the first period

    def sample(self, procs: Mapping) -> None:
        for name, proc in procs.items():
            if proc.returncode is None:  # never reaps (poll() would): the supervisor does that
                cpu = cpu_seconds(proc.pid)
                if cpu is not None:
                    self.last[name] = cpu

    def mark_start(self, procs: Mapping) -> None:
        if self.at_start is None:
            self.sample(procs)
            self.at_start = dict(self.last)
            self.startup = time.monotonic() - self.t0

    def per_period(self, periods: int) -> dict[str, float]:
        """s of CPU per period for each process that ran through the run (start-up excluded); {} before a first
        period or without periods."""
        if self.at_start is None or periods <= 0:
            return {}
        return {n: (self.last[n] - self.at_start.get(n, 0.0)) / periods for n in self.last if n in self.at_start}

    def report(self, periods: int) -> str:
        """The lines the launcher prints after the table."""
        if self.at_start is None:
            return 'CPU per simulated period: no first period seen (the plant or rig did not start)'
        cost = self.per_period(periods)
        shown = ', '.join(f'{n} {v * 1e3:.3f}' for n, v in sorted(cost.items(), key=lambda x: -x[1]))
        return (f'CPU per simulated period [ms] (user + system, {periods} periods, start-up excluded): total '
                f'{sum(cost.values()) * 1e3:.3f}; {shown}\nstart-up to the first period: {self.startup:.2f} s')
