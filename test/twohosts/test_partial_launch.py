"""Partial launches (``msbs launch --only``): two halves on one domain are the whole launch, bit for bit; a side
that loses its peer names the quiet topic and exits 6; bad partial options are refused before anything starts."""
from __future__ import annotations

import os
import signal
import subprocess
import sys

import numpy as np
import pytest
from msbs_core.sim.report import load_result
from msbs_testing.graph import Launch, ros_env

pytestmark = pytest.mark.timeout(300)
SEED = '3'
STEP = ('--mode', 'lockstep', '--experiment', 'step', '--duration', '1.5', '--seed', SEED)


def _whole(tmp_path, domain_id, *args):
    result = tmp_path / 'whole.npz'
    with Launch(*STEP, *args, '--result', str(result), domain_id=domain_id, cwd=tmp_path / 'whole') as launch:
        code, out = launch.wait(180)
    assert code == 0, out[-3000:]
    return load_result(result)


def _halves(tmp_path, domain_id, rig_args=(), ctl_args=()):
    result = tmp_path / 'halves.npz'
    rig = Launch(*STEP, '--only', 'rig', *rig_args, domain_id=domain_id, cwd=tmp_path / 'rig')
    ctl = Launch(*STEP, '--only', 'controller,experiment_driver', *ctl_args, '--result', str(result),
                 domain_id=domain_id, cwd=tmp_path / 'ctl')
    try:
        code_ctl, out_ctl = ctl.wait(180)
        code_rig, out_rig = rig.wait(60)
    finally:
        ctl.close()
        rig.close()
    both = f'controller side:\n{out_ctl[-3000:]}\nrig side:\n{out_rig[-3000:]}'
    assert code_ctl == 0, both
    assert code_rig == 0, both
    return load_result(result), out_rig, out_ctl


def test_two_partial_launches_are_the_whole_lockstep_launch_bit_for_bit(tmp_path, domain_ids):
    a, b = domain_ids(2)
    whole = _whole(tmp_path, a)
    halves, out_rig, out_ctl = _halves(tmp_path, b)
    assert np.array_equal(whole['t'], halves['t'])
    assert np.array_equal(whole['pose'], halves['pose'])  # bit for bit
    assert 'RMSE of the step experiment' in out_ctl  # the driver's side prints the summary
    assert "the other side's experiment driver ended the run cleanly" in out_rig
    assert 'discovery range LOCALHOST' in out_rig and 'discovery range LOCALHOST' in out_ctl


def test_a_shared_run_id_and_a_composed_rig_give_the_same_run(tmp_path, domain_ids):
    a, b = domain_ids(2)
    whole = _whole(tmp_path, a)
    halves, out_rig, _ = _halves(tmp_path, b, ('--run-id', 'bench42', '--rig', 'composed'), ('--run-id', 'bench42'))
    # the driver observes the pose stream without holding the chain: beside a composed rig it may miss a period
    ka, kb = np.rint(whole['t'] * 1e3).astype(int), np.rint(halves['t'] * 1e3).astype(int)
    common, ia, ib = np.intersect1d(ka, kb, return_indices=True)
    assert len(common) > 0.5 * len(ka)
    assert np.array_equal(whole['pose'][ia], halves['pose'][ib])
    assert 'run id bench42' in out_rig
    assert 'started rig_nodes' in out_rig  # the rig's three nodes in one process


def test_a_side_that_loses_its_peer_names_the_quiet_topic_and_exits_6(tmp_path, domain_id):
    rig = Launch('--mode', 'realtime', '--realtime-priority', '0', '--experiment', 'hold', '--duration', '60',
                 '--only', 'rig', '--peer-timeout', '2', domain_id=domain_id, cwd=tmp_path / 'rig')
    ctl = Launch('--mode', 'realtime', '--realtime-priority', '0', '--experiment', 'hold', '--duration', '60',
                 '--only', 'controller,experiment_driver', '--peer-timeout', '2', domain_id=domain_id,
                 cwd=tmp_path / 'ctl')
    try:
        assert ctl.read_until(r'external wrenches published', 120), ctl.text()[-3000:]
        assert ctl.read_until(r'\[peer_watch\].*run started', 60), ctl.text()[-3000:]
        os.kill(rig.proc.pid, signal.SIGKILL)  # the rig's host goes away: its nodes follow their launcher
        code, out = ctl.wait(60)
    finally:
        ctl.close()
        rig.close()
    assert code == 6, out[-3000:]
    assert 'peer lost: no message on /msbs/' in out


@pytest.mark.parametrize(('args', 'expected'), [
    (('--only', 'plant,brain'), "'brain' is not a node"),
    (('--only', 'recorder'), 'runs nothing here'),
    (('--only', 'plant', '--rig', 'emulated', '--run-id', 'r1'), 'is one rig node'),
    (('--run-id', 'a b'), 'is not a run id'),
    (('--only', 'plant'), 'the same --run-id ID on both'),
    (('--peer', 'not an address!'), 'is not an address'),
    (('--discovery', 'everywhere'), 'invalid choice'),
])
def test_bad_partial_options_are_refused_before_anything_starts(args, expected, domain_id, tmp_path):
    proc = subprocess.run([sys.executable, '-m', 'msbs_ros.cli', 'launch', '--experiment', 'step', *args],
                          env=ros_env(domain_id, HOME=str(tmp_path)), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert expected in proc.stderr
    assert 'started' not in proc.stdout
