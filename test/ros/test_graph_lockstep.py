"""The graph as separate processes, launched with `msbs launch` as a user does: lockstep equals the in-process
simulation, two launches on different domain ids do not interfere."""
from __future__ import annotations

import numpy as np
import pytest
from msbs_core.sim import experiments
from msbs_core.sim.report import load_result
from msbs_core.sim.run_config import load_run_config
from msbs_core.sim.simulation import Schedule, Simulation
from msbs_testing.graph import Launch

pytestmark = pytest.mark.timeout(180)


def reference(experiment: str, duration: float, seed: int):
    """The plain in-process Simulation of the same config and seed (no wire adapter: the core's components
    exchange attitude in the messages' encoding, so the graph must equal it bit for bit)."""
    cfg = load_run_config()
    sim = Simulation(cfg, seed=seed)
    if experiment == 'step':
        sched = experiments.step_schedule(cfg, sim.spec.equilibrium)
    else:
        sched = Schedule(duration)
    sched.duration = duration
    return sim.run(sched), sim.spec.equilibrium


def test_lockstep_step_experiment_equals_in_process_simulation(tmp_path, domain_id):
    result_file = tmp_path / 'step.npz'
    launch = Launch('--mode', 'lockstep', '--experiment', 'step', '--duration', '3', '--result', str(result_file),
                    domain_id=domain_id)
    try:
        code, out = launch.wait(150)
    finally:
        launch.close()
    assert code == 0, out[-3000:]
    assert 'RMSE of the step experiment' in out and 'paper' in out
    r = load_result(result_file)
    traj, eq = reference('step', 3.0, seed=0)
    assert r['pose'].shape == traj.pose.shape == (3000, 6)
    np.testing.assert_array_equal(r['t'], traj.t)
    diff = np.abs(r['pose'] - traj.pose).max()
    print(f'max |graph - in-process| over 3000 periods: {diff:.3g} (bit-equal: {diff == 0})')
    assert diff <= 1e-9
    for name in ('measured', 'currents'):  # what the driver recorded besides the pose (NaN where absent)
        if name in r:
            a, b = r[name], getattr(traj, name)
            ok = np.isfinite(a).all(axis=1)
            if ok.any():
                assert np.abs(a[ok] - b[ok]).max() <= 1e-9, name
    # held: bounded near the equilibrium; settled to each setpoint (x up at 0.5 s, back at 1.5 s, y up at 2.5 s)
    dev = np.abs(r['pose'] - eq)
    assert dev[:, :3].max() < 3e-3 and dev[:, 3:].max() < 0.05
    t, x, y = r['t'], r['pose'][:, 0] - eq[0], r['pose'][:, 1] - eq[1]
    amp = load_run_config().vector('experiments.step.amplitude')
    settled_up = (t >= 1.3) & (t < 1.5)
    settled_back = (t >= 2.3) & (t < 2.5)
    assert abs(x[settled_up].mean() - amp[0]) < 0.05 * amp[0]
    assert abs(x[settled_back].mean()) < 0.05 * amp[0]
    assert abs(y[(t >= 2.8) & (t < 3.0)].mean() - amp[1]) < 0.1 * amp[1]


def test_two_launches_on_different_domains_do_not_interfere(tmp_path, domain_ids):
    a, b = domain_ids(2)
    runs = {a: 1, b: 2}  # domain id -> seed: cross-talk would mix two different noise streams
    launches = {d: Launch('--mode', 'lockstep', '--experiment', 'hold', '--duration', '1', '--seed', str(s),
                          '--result', str(tmp_path / f'{d}.npz'), domain_id=d) for d, s in runs.items()}
    try:
        outcomes = {d: launch.wait(150) for d, launch in launches.items()}
    finally:
        for launch in launches.values():
            launch.close()
    for d, (code, out) in outcomes.items():
        assert code == 0, f'domain {d}: ' + out[-3000:]
    poses = {}
    for d, seed in runs.items():
        r = load_result(tmp_path / f'{d}.npz')
        traj, _ = reference('hold', 1.0, seed)
        assert np.abs(r['pose'] - traj.pose).max() <= 1e-9, f'domain {d}'
        poses[d] = r['pose']
    assert not np.array_equal(poses[a], poses[b])  # the two runs really were different


@pytest.mark.parametrize('rig', ['nodes', 'emulated'])
def test_control_rate_parameter_reaches_every_component(rig, tmp_path, domain_id):
    """control_rate 500 Hz for every node (a params file under /**) equals the in-process run at control.rate 500:
    the nodes' own parameter, not module state, builds their components."""
    params = tmp_path / 'rate.yaml'
    params.write_text('/**:\n  ros__parameters:\n    control_rate: 500.0\n')
    result = tmp_path / 'r.npz'
    launch = Launch('--mode', 'lockstep', '--rig', rig, '--experiment', 'hold', '--duration', '1', '--seed', '2',
                    '--params', str(params), '--result', str(result), domain_id=domain_id, cwd=tmp_path)
    try:
        code, out = launch.wait(150)
    finally:
        launch.close()
    assert code == 0, out[-3000:]
    graph = load_result(result)
    cfg = load_run_config(overrides={'control': {'rate': 500.0}})
    ref = Simulation(cfg, seed=2).run(experiments.named_schedule(cfg, 'hold', 1.0))
    assert len(graph['t']) == len(ref.t) == 500
    assert np.array_equal(graph['pose'], ref.pose)
