"""The realtime preflight: the first second of a realtime run judged against its deadlines; a machine whose round
trip does not fit the rig's budget is refused at once (exit 2, one line with the figures and the options), unless
--force."""
from __future__ import annotations

import re

import pytest
from msbs_ros.nodes.preflight import Preflight
from msbs_ros.process import EXIT_MODEL_LOST, EXIT_REFUSED
from msbs_testing.graph import Launch, preflight_refusal

DT = 1e-3


def _flown(lateness, lead=2, held=0, slack=0.0) -> Preflight:
    p = Preflight(20, 20 + len(lateness), DT, slack, lead=lead)  # the budget from the stamps' lead
    for x in lateness:
        p.add(x)
    p.held = held
    return p


def test_round_trip_is_the_budget_plus_the_lateness():
    p = _flown([-2.0e-3] * 50 + [-1.0e-3] * 49 + [0.5e-3])
    f = p.figures()
    assert p.budget_periods == 3 and f['budget'] == pytest.approx(3e-3)
    p.chain_periods = 4  # as the sensor and the amplifier report it
    assert p.figures()['budget'] == pytest.approx(4e-3) and p.figures()['round trip p50'] == pytest.approx(2.5e-3)
    assert f['round trip p50'] == pytest.approx(3e-3 - 1.5e-3)  # median lateness -1.5 ms
    assert f['round trip p99'] == pytest.approx(3e-3 + 0.5e-3 * 0.01 + (-1.0e-3) * 0.99, abs=1e-9)
    assert f['late'] == 1 and f['periods'] == 100
    assert p.passed() and p.verdict().startswith('realtime preflight passed: ')


def test_a_round_trip_over_the_budget_is_refused_naming_the_figures_and_the_options():
    p = _flown([0.2e-3] * 10 + [-1e-3] * 90)  # 10 % late: p99 over the budget
    assert not p.passed()
    v = p.verdict()
    assert re.search(r'round trip p50 [0-9.]+ ms, p99 3\.20 ms; budget 3\.00 ms \(3 periods of 1 ms\); 10 of 100 '
                     r'periods late', v), v
    assert '--mode lockstep --rtf 1' in v and '--force' in v
    assert 'running on (force)' in p.verdict(force=True)


def test_a_preflight_ends_as_soon_as_its_verdict_is_known():
    p = Preflight(20, 1020, DT)
    for _ in range(10):
        p.add(0.5e-3)
    assert not p.failed_already()  # 10 late of 1000: still within 1 %
    p.held = 1
    assert p.failed_already() and not p.passed()


def test_slack_and_overtaken_periods_count():
    on_time = [-1.0e-3] * 100  # round trip 2 ms of a 3 ms budget
    assert _flown(on_time).passed()
    assert not _flown(on_time, slack=1.5e-3).passed()  # 1 ms to spare, 1.5 asked
    assert not _flown(on_time, held=5).passed()  # 5 % of the periods overtaken and held
    assert _flown(on_time, held=1).figures()['late'] == 1


def test_preflight_is_judged_once():
    p = Preflight(20, 1020, DT)
    assert p.active(20) and p.active(1019) and not p.active(1020) and not p.active(19)
    p.done = True
    assert not p.active(500)  # a reset's periods 0.. are not judged again


@pytest.mark.timeout(300)
def test_a_launch_the_preflight_refuses_exits_2_and_force_runs_on(tmp_path, domain_ids):
    """More slack asked than the budget holds: refused on any machine, in one line; with --force the run goes on."""
    a, b = domain_ids(2)
    params = tmp_path / 'params.yaml'
    params.write_text('plant:\n  ros__parameters:\n    preflight_slack: 0.01\n')
    args = ('--mode', 'realtime', '--experiment', 'hold', '--duration', '3', '--params', str(params))
    with Launch(*args, domain_id=a, cwd=tmp_path / 'refused', preflight=True) as launch:
        code, out = launch.wait(150)
    assert code == EXIT_REFUSED, out[-3000:]
    preflight_refusal(out, 'rig_nodes', r'3 periods of 1 ms, 10 ms slack asked')
    assert 'RMSE' not in out  # no run was played
    with Launch(*args, '--force', domain_id=b, cwd=tmp_path / 'forced', preflight=True) as launch:
        code, out = launch.wait(150)
    # a loaded machine may lose the realtime model; what is tested is that the run went on
    assert code in (0, EXIT_MODEL_LOST), out[-3000:]
    assert re.search(r'\[plant\]: realtime preflight failed: .*; running on \(force\)', out), out[-3000:]
    periods = re.search(r'RMSE of the hold experiment \((\d+) periods\)', out)
    assert periods, out[-3000:]  # the run was played
    assert code == EXIT_MODEL_LOST or periods.group(1) == '3000', out[-3000:]  # held: every period of the 3 s
