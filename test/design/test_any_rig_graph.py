"""The node graph with a 6-coil rig: `msbs launch --mode lockstep --experiment hold` through MSBS_SIM_CONFIG
(plant.rig_file = the 6-coil rig), its messages carrying the rig file's six coil names."""
from __future__ import annotations

import numpy as np
import pytest
from msbs_core.sim.report import load_result
from msbs_core.sim.run_config import load_run_config
from msbs_core.sim.simulation import Schedule, Simulation
from msbs_testing.graph import Launch

from design.rigs import RIGS

pytestmark = pytest.mark.timeout(240)


def test_lockstep_hold_with_a_6_coil_rig(tmp_path, domain_id):
    cfg_file = tmp_path / 'run6.yaml'
    cfg_file.write_text(f'plant:\n  rig_file: {RIGS[6]}\n  table: rig\n')
    result = tmp_path / 'hold.npz'
    launch = Launch('--mode', 'lockstep', '--experiment', 'hold', '--duration', '1', '--result', str(result),
                    domain_id=domain_id, env={'MSBS_SIM_CONFIG': str(cfg_file)})
    try:
        code, out = launch.wait(200)
    finally:
        launch.close()
    assert code == 0, out[-3000:]
    r = load_result(result)
    assert r['currents'].shape[1] == 6
    sim = Simulation(load_run_config(cfg_file), seed=0)
    traj = sim.run(Schedule(1.0))
    assert r['pose'].shape == traj.pose.shape
    assert np.abs(r['pose'] - traj.pose).max() <= 1e-9  # the graph equals the in-process run of the same rig
