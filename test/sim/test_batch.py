"""The vectorised batch simulation reproduces the scalar Simulation seed by seed."""
from __future__ import annotations

import numpy as np
import pytest
from msbs_core.errors import InputError
from msbs_core.sim import experiments as ex
from msbs_core.sim.batch import BatchSimulation
from msbs_core.sim.run_config import load_run_config
from msbs_core.sim.simulation import Schedule, Simulation

SEEDS = (0, 3, 11)


@pytest.fixture(scope='module')
def cfg():
    return load_run_config(overrides={'experiments': {'step': {'settle': 0.05, 'hold': 0.05}}})


@pytest.mark.parametrize('noise', [True, False])
def test_each_seed_matches_the_scalar_run(cfg, noise):
    batch = BatchSimulation(cfg, seeds=SEEDS, noise=noise)
    sched = ex.step_schedule(cfg, batch.template.spec.equilibrium)
    bt = batch.run(sched)
    assert bt.pose.shape == (len(SEEDS), len(bt.t), 6) and bt.currents.shape == (len(SEEDS), len(bt.t), 8)
    rmse = bt.step_rmse(sched.windows['step'])
    for n, seed in enumerate(SEEDS):
        ref = Simulation(cfg, seed=seed, noise=noise).run(sched)
        got = bt.trajectory(n)
        assert got.t.shape == ref.t.shape
        assert np.max(np.abs(got.pose - ref.pose)) <= 1e-9, f'seed {seed}'
        # the batch does the same operations in the same order: it is in fact bit-equal
        for name in ('pose', 'measured', 'setpoint', 'demand', 'estimate', 'commands', 'currents', 'external',
                     'saturated'):
            assert np.array_equal(getattr(got, name), getattr(ref, name), equal_nan=True), (seed, name)
        assert rmse[n] == ex.step_rmse(ref, sched.windows['step'])
    if noise:  # different seeds, different noise
        assert not np.array_equal(bt.pose[0], bt.pose[1])
    else:
        assert np.array_equal(bt.pose[0], bt.pose[1])


def test_touchdown_ends_a_seed_like_the_scalar_run(cfg):
    # a downward load far beyond what the coils can hold: the model drops to the floor
    sched = Schedule(0.6, wrenches=[(0.05, np.array([0.0, 0.0, -60.0, 0.0, 0.0, 0.0]))])
    batch = BatchSimulation(cfg, seeds=(1, 2))
    bt = batch.run(sched)
    for n, seed in enumerate((1, 2)):
        ref = Simulation(cfg, seed=seed).run(sched)
        assert ref.events and ref.events[0].surface == 'floor'
        assert bt.length[n] == len(ref.t)
        assert [(e.t, e.surface, e.position) for e in bt.events[n]] == [(e.t, e.surface, e.position)
                                                                      for e in ref.events]
        got = bt.trajectory(n)
        assert np.max(np.abs(got.pose - ref.pose)) <= 1e-9
        assert np.all(np.isnan(bt.pose[n, bt.length[n]:]))


def test_coil_model_batch_is_the_kernels():
    with pytest.raises(InputError, match='not vectorised'):
        BatchSimulation(seeds=(0,), model='coil', engine='python')
    sched = Schedule(0.3)
    bt = BatchSimulation(seeds=(0, 4), model='coil').run(sched)
    for n, seed in enumerate((0, 4)):  # each seed of the batch is its own single compiled run, bit for bit
        assert np.array_equal(bt.trajectory(n).pose, Simulation(seed=seed, model='coil').run(sched).pose)
    with pytest.raises(InputError, match='at least one seed'):
        BatchSimulation(seeds=())
