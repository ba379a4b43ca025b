"""A rig's period schedule: which currents each period integrates, and when (no ROS; unit-tested alone).

Period k integrates [t_k, t_k+1) with the currents stamped t_k.  Currents arrive (:meth:`PeriodSchedule.arrive`,
with their monotonic arrival time) and wait in the inbox for their period.  Lockstep, the realtime warm-up and a
paused run's steps take a period once its currents are in (:meth:`PeriodSchedule.take`).  Realtime runs on a
drift-free wall-clock schedule (:meth:`PeriodSchedule.start_clock`): period k is due at start + (k + 1) dt and
runs then with what has arrived (:meth:`PeriodSchedule.run_due`): its own currents (deadline met) or the newest
that came (missed: the DAC holds its output).  A plant later than ``max_catch_up`` periods on its own schedule
slips the schedule by the excess (:meth:`PeriodSchedule.catch_up`) instead of integrating a burst of periods no
feedback can follow.  The realtime preflight (:mod:`msbs_ros.nodes.preflight`) sees every period of its window.
"""
from __future__ import annotations

import math

from msbs_ros.nodes.preflight import Preflight


class PeriodTicker:
    """A drift-free wall-clock schedule of periods: tick k is due at ``start + k * dt`` (monotonic s)."""

    def __init__(self, dt: float, start: float) -> None:
        self.dt, self.start = float(dt), float(start)

    def due(self, k: int) -> float:
        return self.start + k * self.dt


class DeadlineTally:
    """Realtime periods whose currents met or missed their deadline, and the first miss (s of simulated time)."""

    def __init__(self) -> None:
        self.met = 0
        self.missed = 0
        self.first_miss: float | None = None

    def miss(self, t: float | None) -> bool:
        """One period missed at ``t`` (None: a miss that cannot be the run's first, e.g. before any input);
        whether it is the first."""
        self.missed += 1
        if self.first_miss is None and t is not None:
            self.first_miss = t
            return True
        return False

    def values(self) -> dict[str, str]:
        """The /diagnostics values: deadline-met fraction (once a period ran), misses, first miss."""
        total = self.met + self.missed
        out = {'deadline-met fraction': f'{self.met / total:.5f}'} if total else {}
        out['deadline misses'] = str(self.missed)
        out['first deadline miss at t [s]'] = 'none' if self.first_miss is None else f'{self.first_miss:.3f}'
        return out


class PeriodSchedule:
    """The periods of a rig of ``n_coils`` coils at ``dt`` s per period (see the module's description)."""

    def __init__(self, dt: float, n_coils: int, max_catch_up: int) -> None:
        self.dt = float(dt)
        self.n_coils = int(n_coils)
        self.max_catch_up = int(max_catch_up)
        self.preflight: Preflight | None = None  #: realtime: the preflight in progress (or done, kept for figures)
        self.max_lead = 0  #: realtime warm-up: the largest stamp lead of the currents over the waiting period
        self.restart()

    def restart(self) -> None:
        """A new epoch (and the start): nothing queued, no currents yet, no clock, the tallies afresh (the
        preflight is judged once per launch and stays)."""
        self.inbox: dict[int, tuple[list[float], float]] = {}  #: period -> (currents, monotonic arrival time)
        self.dac: list[float] = [0.0] * self.n_coils  #: the newest currents that arrived (a miss holds them)
        self.dac_k = -1  #: their period
        self.ticker: PeriodTicker | None = None  #: realtime: the deadlines; lockstep with rtf: the pace
        self.deadlines = DeadlineTally()
        self.slips = 0  #: times the plant's own lateness shifted the schedule
        self.slipped = 0.0  #: s of wall clock the schedule was shifted by in all

    # -- arrivals ------------------------------------------------------------------------------------------
    def arrive(self, k: int, currents: list[float], arrived: float, next_k: int) -> float | None:
        """The currents of period ``k`` came at ``arrived`` while ``next_k`` is the next period to integrate.
        Queued for their period (None), or, too late for it (realtime), kept as the newest the DAC has seen and
        their lateness (s after their deadline) returned."""
        if k >= next_k:
            self.inbox[k] = (currents, arrived)
            return None
        late = arrived - self.ticker.due(k + 1)
        p = self.preflight
        if p is not None and not p.done and p.first <= k:
            p.answered_late(late)
        if k > self.dac_k:
            self.dac, self.dac_k = currents, k
        return late

    def has(self, k: int) -> bool:
        return k in self.inbox

    def take(self, k: int) -> list[float]:
        """The currents of period ``k``, which are in (:meth:`has`): they become the DAC's."""
        currents, _ = self.inbox.pop(k)
        self.dac, self.dac_k = currents, k
        return currents

    def overtaken(self, k: int) -> int | None:
        """The first period after ``k`` whose currents are in while k's are not (a later period's overtook them
        on the way: the chain's realtime inputs keep the newest only), or None."""
        if k in self.inbox:
            return None
        later = [j for j in self.inbox if j > k]
        return min(later) if later else None

    # -- the realtime clock --------------------------------------------------------------------------------
    def start_clock(self, k: int, now: float, preflight: float = 0.0, slack: float = 0.0) -> None:
        """Realtime: period ``k`` is due one period from ``now``; the first time, the preflight covers the next
        ``preflight`` s of periods (0: none) with ``slack`` s to spare."""
        self.ticker = PeriodTicker(self.dt, now - k * self.dt)
        if self.preflight is None and preflight > 0:
            n = max(1, round(preflight / self.dt))
            self.preflight = Preflight(k, k + n, self.dt, slack, lead=self.max_lead)

    def catch_up(self, k: int, now: float) -> None:
        """More than ``max_catch_up`` periods late on the schedule (the plant itself was not scheduled): shift
        the schedule by the excess, keeping the feedback loop's timing."""
        behind = (now - self.ticker.due(k + 1)) / self.dt - self.max_catch_up
        if behind > 0:
            slip = math.ceil(behind) * self.dt
            self.ticker.start += slip
            self.slips += 1
            self.slipped += slip

    def due(self, k: int, now: float) -> bool:
        """Whether period ``k``'s deadline has passed."""
        return now >= self.ticker.due(k + 1)

    def wait(self, k: int, now: float) -> float:
        """s until period ``k``'s deadline (0 when it has passed)."""
        return max(0.0, self.ticker.due(k + 1) - now)

    def run_due(self, k: int, now: float) -> tuple[list[float], float | None, float, bool]:
        """Period ``k`` at its deadline: (the currents to integrate, their lateness (s, negative: in time) or None
        when they missed it and the DAC's are held, how late the period itself runs (s), whether this is the
        run's first miss)."""
        deadline = self.ticker.due(k + 1)
        entry = self.inbox.pop(k, None)
        if self.in_preflight(k):
            self.preflight.add(None if entry is None else entry[1] - deadline)
        if entry is None:
            return self.dac, None, now - deadline, self.deadlines.miss(k * self.dt)
        currents, arrived = entry
        self.deadlines.met += 1
        self.dac, self.dac_k = currents, k
        return currents, arrived - deadline, now - deadline, False

    def drop_stale(self, k: int) -> None:
        """Forget currents of periods before ``k`` (they came after their period ran)."""
        for stale in [j for j in self.inbox if j < k]:
            del self.inbox[stale]

    # -- the preflight -------------------------------------------------------------------------------------
    def in_preflight(self, k: int) -> bool:
        """Period ``k`` is in the preflight's window and its verdict not known yet."""
        p = self.preflight
        return p is not None and p.active(k) and not p.failed_already()

    def preflight_over(self, k: int) -> bool:
        """The preflight's periods are done (``k`` is next), or its verdict known early; not judged yet."""
        return self.preflight is not None and not self.preflight.done and not self.in_preflight(k)

    def values(self) -> dict[str, str]:
        """The realtime /diagnostics values: deadlines, slips."""
        return {**self.deadlines.values(), 'schedule slips': str(self.slips),
                'schedule slipped [s]': f'{self.slipped:.4f}'}
