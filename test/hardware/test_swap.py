"""The swap by configuration alone: the same lockstep step experiment with each controller plugin and with the
emulated rig behind the hardware lifecycle equals the in-process run of the same plugin, bit for bit."""
from __future__ import annotations

import numpy as np
import pytest
from msbs_core.sim import experiments
from msbs_core.sim.report import load_result
from msbs_core.sim.simulation import Simulation
from msbs_testing.graph import Launch

DURATION = 1.0


@pytest.mark.parametrize('plugin, rig', [('lqr', 'nodes'), ('pd', 'emulated'), ('lqr', 'emulated')])
def test_lockstep_step_equals_in_process(plugin, rig, tmp_path, domain_id):
    result = tmp_path / 'result.npz'
    launch = Launch('--mode', 'lockstep', '--experiment', 'step', '--duration', str(DURATION), '--controller',
                    plugin, '--rig', rig, '--result', str(result), domain_id=domain_id, cwd=tmp_path)
    try:
        code, out = launch.wait(120)
    finally:
        launch.close()
    assert code == 0, out[-3000:]
    graph = load_result(result)
    sim = Simulation(seed=0, controller=plugin)
    ref = sim.run(experiments.named_schedule(sim.config, 'step', DURATION))
    assert len(graph['t']) == len(ref.t)
    diff = float(np.max(np.abs(graph['pose'] - ref.pose)))
    print(f'\n{plugin} on the {rig} rig (lockstep, {DURATION} s): max |graph - in-process| = {diff:.3g}')
    assert diff <= 1e-9
