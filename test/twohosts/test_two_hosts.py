"""The rig on one host and its controller on another: two network namespaces joined by a veth pair, discovery
by static peers, data over UDP across the link.  Lockstep equals the one-host run bit for bit; realtime over the
link equals it up to its first deadline miss and reports the deadline-met fraction and the currents' lateness."""
from __future__ import annotations

import json

import numpy as np
import pytest
from msbs_core.sim.report import load_result
from msbs_testing.graph import Launch, first_departure
from msbs_testing.netns import LINK_ENV, two_hosts, why_not

pytestmark = pytest.mark.timeout(420)
SEED = '3'
RIG = ('--only', 'rig')
CONTROL = ('--only', 'controller,experiment_driver')


@pytest.fixture
def hosts():
    """(rig host, controller host); both namespaces are removed however the test ends."""
    reason = why_not()
    if reason:
        pytest.skip(f'two hosts need network namespaces: {reason}')
    with two_hosts() as pair:
        yield pair


def run_across(tmp_path, rig_host, ctl_host, domain_id, *args, name='link', rig_args=(), ctl_args=(), ok=(0,)):
    """One run with the rig side on ``rig_host`` and the controller side on ``ctl_host``: (result, rig output);
    ``ok``: the driver side's accepted exit codes."""
    result = tmp_path / f'{name}.npz'
    common = (*args, '--seed', SEED)
    rig = Launch(*common, *RIG, '--peer', ctl_host.address, *rig_args, domain_id=domain_id,
                 cwd=tmp_path / f'{name}_rig', env=LINK_ENV, prefix=tuple(rig_host.argv()))
    ctl = Launch(*common, *CONTROL, '--peer', rig_host.address, *ctl_args, '--result', str(result),
                 domain_id=domain_id, cwd=tmp_path / f'{name}_ctl', env=LINK_ENV, prefix=tuple(ctl_host.argv()))
    try:
        code_ctl, out_ctl = ctl.wait(300)
        code_rig, out_rig = rig.wait(60)
    finally:
        ctl.close()
        rig.close()
    assert code_ctl in ok, out_ctl[-3000:]
    assert code_rig == 0, out_rig[-3000:]
    assert f'static peers {ctl_host.address}' in out_rig
    return load_result(result), out_rig


def run_one_host(tmp_path, domain_id, *args, name='one'):
    result = tmp_path / f'{name}.npz'
    with Launch(*args, '--seed', SEED, '--result', str(result), domain_id=domain_id, cwd=tmp_path / name) as launch:
        code, out = launch.wait(300)
    assert code == 0, out[-3000:]
    return load_result(result)


def plant_health(result) -> dict[str, str]:
    return json.loads(str(result['diagnostics']))['plant: health']


def test_lockstep_across_the_link_equals_the_one_host_run_bit_for_bit(tmp_path, hosts, domain_ids):
    rig_host, ctl_host = hosts
    a, b = domain_ids(2)
    step = ('--mode', 'lockstep', '--experiment', 'step', '--duration', '1.5')
    one = run_one_host(tmp_path, a, *step)
    before = rig_host.link_packets()
    link, _ = run_across(tmp_path, rig_host, ctl_host, b, *step)
    received, sent = (x - y for x, y in zip(rig_host.link_packets(), before, strict=True))
    assert np.array_equal(one['t'], link['t'])
    assert np.array_equal(one['pose'], link['pose'])  # bit for bit
    periods = len(link['t'])
    # the chain crossed the veth: every period's measurement and true pose out, its command in
    assert sent > 2 * periods and received > periods, (sent, received, periods)
    print(f'\nlockstep step {periods} periods: real-time factor one host {float(one["real_time_factor"]):.3f}, '
          f'across the link {float(link["real_time_factor"]):.3f}; veth packets sent {sent}, received {received}')


def test_realtime_across_the_link_equals_lockstep_up_to_its_first_miss(tmp_path, hosts, domain_ids):
    rig_host, ctl_host = hosts
    a, b = domain_ids(2)
    experiment = ('--experiment', 'step', '--duration', '2.5')
    lock = run_one_host(tmp_path, a, '--mode', 'lockstep', *experiment)
    # 4 (model lost) is accepted: on a loaded 2-core machine the misses may lose the model; the run must still
    # equal lockstep up to its first miss
    rt, _ = run_across(tmp_path, rig_host, ctl_host, b, '--mode', 'realtime', *experiment, name='rt', ok=(0, 4))
    health = plant_health(rt)
    fraction = float(health['deadline-met fraction'])
    assert 0.0 <= fraction <= 1.0
    first_miss = first_departure(rt)
    ka, kb = np.rint(lock['t'] * 1e3).astype(int), np.rint(rt['t'] * 1e3).astype(int)
    common, ia, ib = np.intersect1d(ka, kb, return_indices=True)
    # a lost model does not end the run: the plant runs every period to the end, and the driver records them
    assert len(common) > 0.9 * len(ka), f'the driver lost most periods: it has {len(common)} of {len(ka)}'
    differ = np.nonzero(np.any(lock['pose'][ia] != rt['pose'][ib], axis=1))[0]
    parted = None if not len(differ) else float(common[differ[0]] * 1e-3)
    if first_miss is None:
        assert parted is None, f'no deadline missed, yet the runs part at t = {parted:.3f} s'
    else:  # a miss at period m changes the currents of m: the pose of m + 1 is the first that may differ
        assert parted is None or parted >= first_miss + 1e-3 - 1e-9, (parted, first_miss)
    print(f'\nrealtime across the link: deadline-met fraction {fraction:.5f}, currents lateness p50 '
          f'{health.get("currents lateness p50 [ms]")} ms, p99 {health.get("currents lateness p99 [ms]")} ms, '
          f'first miss {first_miss}, first difference from lockstep {parted}')
