"""The plant's period schedule without a graph: arrivals and the clock in, the periods to integrate, the misses,
the slips and the preflight's periods out (nodes/schedule.py)."""
from __future__ import annotations

import pytest
from msbs_ros.nodes.schedule import PeriodSchedule

DT = 1e-3
A, B, C = [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]


def test_lockstep_takes_each_period_once_its_currents_are_in():
    s = PeriodSchedule(DT, 2, max_catch_up=5)
    assert not s.has(0)
    assert s.arrive(1, B, 0.0, next_k=0) is None  # queued for its period, even ahead of the one waiting
    assert s.arrive(0, A, 0.0, next_k=0) is None
    assert s.has(0) and s.take(0) == A and (s.dac, s.dac_k) == (A, 0)
    assert s.take(1) == B and not s.has(1) and s.dac_k == 1


def test_realtime_runs_each_period_at_its_deadline_with_its_own_currents_or_the_newest():
    s = PeriodSchedule(DT, 2, max_catch_up=5)
    s.start_clock(0, now=10.0)  # period 0 due at 10.001
    s.arrive(0, A, 10.0004, next_k=0)
    assert not s.due(0, 10.0009) and s.wait(0, 10.0009) == pytest.approx(1e-4)
    currents, late, tick_late, first = s.run_due(0, 10.0012)
    assert currents == A and late == pytest.approx(-6e-4) and tick_late == pytest.approx(2e-4) and not first
    currents, late, _, first = s.run_due(1, 10.002)  # nothing came for period 1: the DAC holds period 0's
    assert currents == A and late is None and first
    assert s.run_due(2, 10.003)[3] is False  # a second miss is not the first
    assert s.arrive(1, B, 10.0035, next_k=3) == pytest.approx(1.5e-3)  # too late for its period: lateness back
    assert (s.dac, s.dac_k) == (B, 1)  # ... yet the newest value the DAC has seen
    s.arrive(0, C, 10.004, next_k=3)
    assert s.dac == B  # an older period's currents never replace newer ones
    assert s.deadlines.values() == {'deadline-met fraction': '0.33333', 'deadline misses': '2',
                                    'first deadline miss at t [s]': '0.001'}


def test_a_plant_late_on_its_own_schedule_slips_it_by_the_excess():
    s = PeriodSchedule(DT, 2, max_catch_up=5)
    s.start_clock(0, now=0.0)
    s.catch_up(0, now=DT + 4.0 * DT)  # 4 periods late: within max_catch_up, no slip
    assert s.slips == 0
    s.catch_up(0, now=DT + 7.5 * DT)  # 7.5 late: 2.5 over, the schedule shifts by 3 whole periods
    assert s.slips == 1 and s.slipped == pytest.approx(3 * DT) and s.ticker.start == pytest.approx(3 * DT)
    assert s.values()['schedule slips'] == '1'


def test_warm_up_knows_a_period_overtaken_by_a_later_one_and_stale_currents_are_dropped():
    s = PeriodSchedule(DT, 2, max_catch_up=5)
    s.arrive(3, C, 0.0, next_k=2)
    assert s.overtaken(2) == 3
    s.arrive(2, B, 0.0, next_k=2)
    assert s.overtaken(2) is None  # its own currents are in
    s.drop_stale(3)
    assert not s.has(2) and s.has(3)


def test_the_preflight_covers_its_window_once_per_launch():
    s = PeriodSchedule(DT, 2, max_catch_up=5)
    s.max_lead = 2
    s.start_clock(20, now=0.0, preflight=0.01)  # 10 periods from period 20
    p = s.preflight
    assert (p.first, p.end, p.lead) == (20, 30, 2)
    for k in range(20, 30):
        assert s.in_preflight(k) and not s.preflight_over(k)
        s.arrive(k, A, (k - 20) * DT + 5e-4, next_k=k)
        s.run_due(k, (k - 19) * DT)
    assert s.preflight_over(30) and p.passed() and p.figures()['periods'] == 10
    p.done = True
    s.restart()  # a reset: everything afresh but the preflight, which is judged once
    s.start_clock(0, now=1.0, preflight=0.01)
    assert s.preflight is p and not s.in_preflight(0) and s.ticker.due(1) == pytest.approx(1.0 + DT)
    assert s.dac == [0.0, 0.0] and s.dac_k == -1 and s.deadlines.missed == 0


def test_a_preflight_with_most_periods_missed_is_over_at_once():
    s = PeriodSchedule(DT, 2, max_catch_up=5)
    s.start_clock(0, now=0.0, preflight=1.0)  # 1000 periods; more than 10 missed decides it
    for k in range(11):
        s.run_due(k, (k + 1) * DT)
    assert s.preflight_over(11) and not s.preflight.passed()
