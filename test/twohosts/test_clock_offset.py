"""A controller whose own clock is far off the rig's: its command stamps are the measurements' it steps on, the
rig side checks them against its own clock only, so it neither rejects nor mis-times a command."""
from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from msbs_core.sim.report import load_result
from msbs_ros.launch.graph import LaunchOptions, graph_processes
from msbs_ros.launch.partial import parse_only
from msbs_testing.graph import Launch, Probe, ros_env, wait_until

from msbs_ros import qos, topics

pytestmark = pytest.mark.timeout(480)
SEED = 3
STEP = ('--mode', 'lockstep', '--experiment', 'step', '--duration', '1.5', '--seed', str(SEED))


def _offset_controller(domain_id: int) -> list[str]:
    """The controller side's command line with the controller on the system clock (use_sim_time false): its
    now() is about 1.8e9 s ahead of the rig's simulated time."""
    specs, _ = graph_processes(LaunchOptions(experiment='step', duration=1.5, seed=SEED, domain_id=domain_id,
                                             only=parse_only('controller')))
    argv = next(s.argv for s in specs if s.name == topics.CONTROLLER)
    assert 'use_sim_time:=true' in argv
    return ['use_sim_time:=false' if a == 'use_sim_time:=true' else a for a in argv]


def test_a_controller_clock_offset_is_neither_rejected_nor_mis_timed(tmp_path, domain_ids):
    a, b = domain_ids(2)
    whole = tmp_path / 'whole.npz'
    with Launch(*STEP, '--result', str(whole), domain_id=a, cwd=tmp_path / 'whole') as launch:
        code, out = launch.wait(180)
    assert code == 0, out[-3000:]

    result = tmp_path / 'offset.npz'
    probe = Probe(b, [(DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS)])
    controller = subprocess.Popen(_offset_controller(b), env=ros_env(b), stdout=subprocess.PIPE,
                                  stderr=subprocess.STDOUT, text=True)
    side = Launch(*STEP, '--only', 'rig,experiment_driver', '--result', str(result), domain_id=b,
                  cwd=tmp_path / 'side')
    try:
        code, out = side.wait(180)
    finally:
        side.close()
        controller.kill()
        ctl_out = controller.communicate(timeout=30)[0]
        stamps = {s.name.split(':')[0]: m.header.stamp.sec for _, m in probe.received[topics.DIAGNOSTICS]
                  for s in m.status}
        probe.close()
    assert code == 0, out[-3000:] + '\n--- controller:\n' + ctl_out[-2000:]
    # the offset was real: the controller stamps its own reports on its clock, the plant on simulated time
    assert stamps.get('controller', 0) > 1e9 and stamps.get('plant', 1e9) < 1e3, stamps
    same, shifted = load_result(whole), load_result(result)
    assert np.array_equal(same['pose'], shifted['pose'])  # not mis-timed: bit for bit the one-clock run
    health = json.loads(str(shifted['diagnostics']))
    for node, counter in (('amplifier', 'commands rejected'), ('controller', 'measurements rejected'),
                          ('plant', 'currents rejected')):
        assert int(health[f'{node}: health'].get(counter, '0')) == 0, (node, health[f'{node}: health'])
    assert wait_until(lambda: controller.poll() is not None, 10)
