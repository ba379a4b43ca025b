"""The compiled closed loop (msbs_core.kernel) against the Python reference it repeats.

Tolerance: every recorded signal of every period (true pose, measured pose, setpoint, demand, estimate, commands,
currents, external wrench, saturation) and the plant's 13 states within 1e-12 of the reference, relative to that
signal's largest magnitude over the run (a column that is zero throughout must be zero).  The kernel does the
reference's operations in its order (the one matrix product, B @ i, through the same BLAS call), so where the
operations allow it the runs are bit-equal, and on this machine they are: that is asserted too.
The compiled functions are cached on disk by numba, so only the first test session on a machine compiles.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from design.rigs import RIGS
from msbs_core.cli.main import main
from msbs_core.kernel import compiled, pack
from msbs_core.sim import experiments as ex
from msbs_core.sim.batch import BatchSimulation
from msbs_core.sim.builders import build_plant
from msbs_core.sim.run_config import load_run_config
from msbs_core.sim.simulation import Schedule, Simulation

RELATIVE = 1e-12
SIGNALS = ('t', 'pose', 'measured', 'setpoint', 'demand', 'estimate', 'commands', 'currents', 'external', 'saturated')
SEEDS = (0, 1, 7)

pytestmark = pytest.mark.skipif(compiled.loop_module() is None, reason='numba is not installed')


def assert_matches(got, ref, label: str) -> None:
    """``got`` within RELATIVE of ``ref`` per signal column (relative to the column's peak), NaN where ref's is."""
    assert len(got.t) == len(ref.t), label
    assert got.events == ref.events, label
    for name in SIGNALS:
        a = np.asarray(getattr(got, name), dtype=float).reshape(len(ref.t), -1)
        b = np.asarray(getattr(ref, name), dtype=float).reshape(len(ref.t), -1)
        assert np.array_equal(np.isnan(a), np.isnan(b)), (label, name)
        scale = np.nanmax(np.abs(b), axis=0, initial=0.0)
        err = np.nanmax(np.abs(a - b), axis=0, initial=0.0)
        assert np.all(err <= RELATIVE * scale), (label, name, (err / np.where(scale > 0, scale, 1.0)).max())


@pytest.fixture(scope='module')
def cfg():
    return load_run_config()


@pytest.mark.parametrize('experiment', ['step', 'drag'])
@pytest.mark.parametrize('seed', SEEDS)
def test_kernel_equals_the_reference(cfg, experiment, seed):
    ref_sim = Simulation(cfg, seed=seed, engine='python')
    sim = Simulation(cfg, seed=seed)
    assert sim.kernel_reason() is None and ref_sim.kernel_reason() == 'engine python'
    sched = ex.named_schedule(cfg, experiment)
    ref, got = ref_sim.run(sched), sim.run(sched)
    assert_matches(got, ref, f'{experiment} seed {seed}')
    for name in SIGNALS:  # bit for bit: the same operations in the same order
        assert np.array_equal(getattr(got, name), getattr(ref, name), equal_nan=True), (experiment, seed, name)
    a, b = ex.analyse(cfg, experiment, sched, got), ex.analyse(cfg, experiment, sched, ref)
    assert json.dumps(a, default=repr, sort_keys=True) == json.dumps(b, default=repr, sort_keys=True)


@pytest.mark.slow
@pytest.mark.parametrize('experiment', ['step', 'drag'])
def test_kernel_lqg_law_equals_the_reference(cfg, experiment):
    ref_sim = Simulation(cfg, seed=4, controller='lqr', engine='python')
    sim = Simulation(cfg, seed=4, controller='lqr')
    assert sim.kernel_reason() is None
    sched = ex.named_schedule(cfg, experiment)
    ref, got = ref_sim.run(sched), sim.run(sched)
    assert_matches(got, ref, f'lqg {experiment}')
    for name in SIGNALS:
        assert np.array_equal(getattr(got, name), getattr(ref, name), equal_nan=True), (experiment, name)


def test_kernel_without_noise_and_from_another_pose(cfg):
    pose = np.array([0.002, -0.001, -0.041, 0.02, -0.01, 0.03])
    sched = Schedule(1.5, setpoints=[(0.2, np.array([0.001, 0.0, -0.04, 0.0, 0.0, 0.0]))],
                     wrenches=[(0.5, np.array([0.3, 0.0, -0.2, 0.0, 0.001, 0.0])), (0.5, np.zeros(6)),
                               (0.9, np.array([0.0, 0.1, 0.0, 0.0, 0.0, -0.002]))])
    for noise in (False, True):
        ref = Simulation(cfg, seed=3, noise=noise, engine='python').run(sched, initial_pose=pose)
        got = Simulation(cfg, seed=3, noise=noise).run(sched, initial_pose=pose)
        assert_matches(got, ref, f'noise {noise}')


def test_touchdown_ends_the_run_as_in_the_reference(cfg):
    sched = Schedule(0.6, wrenches=[(0.05, np.array([0.0, 0.0, -60.0, 0.0, 0.0, 0.0]))])
    ref = Simulation(cfg, seed=0, engine='python').run(sched)
    got = Simulation(cfg, seed=0).run(sched)
    assert ref.events and ref.events[0].surface == 'floor'
    assert_matches(got, ref, 'touchdown')
    # without the stop, the model rests on the floor: contact kept, no new event, the same trajectory
    free = load_run_config(overrides={'plant': {'stop_on_touchdown': False}})
    ref = Simulation(free, seed=0, engine='python').run(sched)
    got = Simulation(free, seed=0).run(sched)
    assert len(ref.t) == 600
    assert_matches(got, ref, 'resting on the floor')


@pytest.mark.parametrize('rig', ['bias', 'voltage'])
def test_bias_currents_and_the_supply_voltage_limit(tmp_path, rig):
    if rig == 'bias':  # a rig of coils alone holds the weight with bias currents (biased allocation)
        cfg = load_run_config(None, {'plant': {'rig_file': str(RIGS[12]), 'table': 'rig'}})
    else:
        import yaml
        from msbs_core.paths import default_rig_file
        doc = yaml.safe_load(default_rig_file().read_text())
        doc['rig']['electromagnets']['supply_voltage'] = '60 V'
        path = tmp_path / 'rig.yaml'
        path.write_text(yaml.safe_dump(doc))
        cfg = load_run_config(None, {'plant': {'rig_file': str(path), 'table': 'rig'}})
    ref_sim, sim = Simulation(cfg, seed=2, engine='python'), Simulation(cfg, seed=2)
    assert (ref_sim.allocator.bias is not None) == (rig == 'bias')
    assert (ref_sim.amplifier.voltage_limit is not None) == (rig == 'voltage')
    sched = ex.step_schedule(cfg, ref_sim.spec.equilibrium)
    sched.duration = 4.0
    ref, got = ref_sim.run(sched), sim.run(sched)
    if rig == 'voltage':
        assert ref.saturated.any() or np.abs(np.diff(ref.currents, axis=0)).max() > 0
    assert_matches(got, ref, rig)


def test_plant_component_step_equals_the_generated_code(cfg):
    """The graph's plant (the core Plant) integrates with the compiled step: its 13 states equal the generated
    Python RK4's, through a touchdown."""
    fast, slow = build_plant(cfg), build_plant(cfg, engine='python')
    assert (fast.engine, slow.engine) == ('kernel', 'python')
    rng = np.random.default_rng(4)
    for k in range(400):
        currents = rng.normal(0.0, 2.0, 8) + (8.0 if k > 300 else 0.0)  # late: drive it into a wall
        w = rng.normal(0.0, 0.05, 6) if k % 50 == 0 else None
        ev_fast, ev_slow = fast.step(1e-3, currents, w), slow.step(1e-3, currents, w)
        assert ev_fast == ev_slow
        a, b = np.array(fast.state_tuple()), np.array(slow.state_tuple())
        assert np.array_equal(a, b) and fast.t == slow.t, k
    assert fast.external_wrench == slow.external_wrench


@pytest.mark.parametrize('controller', ['pd', 'lqr'])
def test_python_components_around_the_compiled_plant_equal_the_kernel(cfg, controller):
    """What the graph runs (the Python sensor, law and amplifier, the core Plant with its compiled step) equals the
    whole-run kernel: the lockstep graph == in-process comparisons hold bit for bit."""
    graph_like = Simulation(cfg, seed=6, controller=controller, engine='python')
    graph_like.plant = build_plant(cfg, graph_like.spec)
    assert graph_like.plant.engine == 'kernel' and graph_like.kernel_reason() == 'engine python'
    sched = ex.step_schedule(cfg, graph_like.spec.equilibrium)
    sched.duration = 3.0
    ref, got = graph_like.run(sched), Simulation(cfg, seed=6, controller=controller).run(sched)
    for name in SIGNALS:
        assert np.array_equal(getattr(got, name), getattr(ref, name), equal_nan=True), name


def test_the_graphs_coil_plant_equals_the_kernels_closed_loop(cfg):
    """The graph's coil-model plant (the core Plant's compiled step, ``loop.rk4_coil``) inside the Python sensor,
    law and amplifier equals the whole-run kernel with the coil model bit for bit (quantisation on): the same
    compiled physics in both."""
    graph_like = Simulation(cfg, seed=2, model='coil', engine='python')
    graph_like.plant = build_plant(cfg, graph_like.spec)
    assert graph_like.plant.engine == 'kernel'
    sched = ex.step_schedule(cfg, graph_like.spec.equilibrium)
    sched.duration = 1.5
    ref, got = graph_like.run(sched), Simulation(cfg, seed=2, model='coil').run(sched)
    for name in SIGNALS:
        assert np.array_equal(getattr(got, name), getattr(ref, name), equal_nan=True), name


@pytest.mark.slow
def test_batch_of_seeds_and_of_designs(cfg):
    seeds = (0, 5, 9)
    sched = ex.step_schedule(cfg, Simulation(cfg).spec.equilibrium)
    sched.duration = 2.0
    bt = BatchSimulation(cfg, seeds=seeds).run(sched)
    for n, seed in enumerate(seeds):
        assert_matches(bt.trajectory(n), Simulation(cfg, seed=seed, engine='python').run(sched), f'seed {seed}')
    # designs: other gains and another rig's table in one call
    other = load_run_config(None, {'control': {'bandwidth_hz': 8.0}, 'plant': {'table': 'rig'}})
    sims = [Simulation(cfg, seed=1), Simulation(other, seed=1)]
    runs = pack.run_batch([pack.pack(s, sched) for s in sims])
    for s, got in zip(sims, runs, strict=True):
        assert_matches(got, Simulation(s.config, seed=1, engine='python').run(sched), 'design')
    assert not np.array_equal(runs[0].pose, runs[1].pose)
    # LQG designs in one call too
    sims = [Simulation(cfg, seed=1, controller='lqr'), Simulation(other, seed=1, controller='lqr')]
    runs = pack.run_batch([pack.pack(s, sched) for s in sims])
    for s, got in zip(sims, runs, strict=True):
        assert_matches(got, Simulation(s.config, seed=1, controller='lqr', engine='python').run(sched), 'lqg design')


@pytest.mark.parametrize('experiment', ['step', 'drag'])
@pytest.mark.parametrize('seed', SEEDS)
def test_coil_model_kernel_equals_the_reference(experiment, seed):
    """The coil model in the compiled loop: its elliptic integrals are the AGM's (scipy's in the reference) and its
    sums run in another order, so the wrench agrees to about 1e-14 of its size, not bit for bit.  Compared with the
    sensor's quantisation off: a rounding step that one side takes and the other does not would move the
    measurement by a whole quantum (1 um) and the runs apart by that much.  The states (true and measured pose)
    within 1e-12 of each signal's peak, the attitude's peak taken as at least 1 rad (the attitude state is a unit
    quaternion: its rounding alone moves roll by ~2e-16 rad, 4e-12 of a 6e-5 rad peak); the signals the derivative
    filter passes through (demand, estimate, commands, currents: 1e-14 m over h = 1 ms) within 1e-11."""
    cfg = load_run_config(None, {'sensor': {'resolution': [0.0] * 6}})
    sim, ref_sim = Simulation(cfg, seed=seed, model='coil'), Simulation(cfg, seed=seed, model='coil', engine='python')
    assert sim.kernel_reason() is None
    sched = ex.named_schedule(cfg, experiment)
    sched.duration = min(sched.duration, 4.0)  # the reference's coil model takes ~0.3 ms per period
    got, ref = sim.run(sched), ref_sim.run(sched)
    assert len(got.t) == len(ref.t) and got.events == ref.events
    worst = {}
    for name, bound in (('pose', 1e-12), ('measured', 1e-12), ('demand', 1e-11), ('estimate', 1e-11),
                        ('commands', 1e-11), ('currents', 1e-11)):
        a, b = np.asarray(getattr(got, name)), np.asarray(getattr(ref, name))
        assert np.array_equal(np.isnan(a), np.isnan(b)), name
        scale = np.nanmax(np.abs(b), axis=0)
        if name in ('pose', 'measured'):
            scale[3:] = np.maximum(scale[3:], 1.0)
        worst[name] = float(np.max(np.nanmax(np.abs(a - b), axis=0) / np.where(scale > 0, scale, 1.0)))
        assert worst[name] <= bound, (name, worst[name])
    assert not np.array_equal(got.pose, Simulation(cfg, seed=seed).run(sched).pose)  # the coil model, not the linear


def test_coil_wrench_kernel_equals_the_rig_at_any_pose():
    """``loop.coil_wrench`` against ``Rig.wrench`` over random poses (5 mm, 6 deg) and currents: 1e-13 of the
    wrench's size; a node on a source's axis (rho = 0) is finite (the series branch)."""
    from msbs_core.components.force_models import load_coil_rig
    from msbs_core.components.rotation import quat_to_matrix
    from msbs_core.kernel import loop
    from msbs_core.physics.loop_field import J_COEFFS
    from msbs_core.physics.loop_force import FAST_SMALL_M

    rig = load_coil_rig()
    node, src = rig.kernel_tables()
    co_p = np.array([1.0, 0.0, rig.n_coils, FAST_SMALL_M])
    rng = np.random.default_rng(3)
    for _ in range(40):
        x = np.zeros(13)
        x[:3] = rig.equilibrium[:3] + rng.uniform(-5e-3, 5e-3, 3)
        q = np.append(rng.uniform(-0.05, 0.05, 3), 1.0)
        x[3:7] = q / np.linalg.norm(q)
        i = rng.uniform(-5.0, 5.0, rig.n_coils)
        out = np.empty(6)
        loop.coil_wrench(x, i, co_p, node, src, np.array(J_COEFFS), out)
        ref = rig.wrench(x[:3], quat_to_matrix(x[3:7]), i)
        assert np.max(np.abs(out - ref)) <= 1e-13 * np.max(np.abs(ref)), (out, ref)
    on_axis = src.copy()
    on_axis[0, :3] = node[0, :3] + 0.05 * on_axis[0, 3:6]  # coil 0's axis through the body's first node
    x = np.zeros(13)
    x[6] = 1.0
    loop.coil_wrench(x, np.ones(rig.n_coils), co_p, node, on_axis, np.array(J_COEFFS), out)
    assert np.all(np.isfinite(out))


def test_what_the_kernel_does_not_compile_runs_the_reference(cfg):
    exact = Simulation(cfg, seed=0, model='coil')
    assert exact.kernel_reason() is None
    exact.plant.force_model.rig = object()  # a rig object without the compiled model's tables
    assert 'is not compiled' in exact.kernel_reason()
    assert compiled.is_cached('closed_loop')  # compiled once, on disk for the next process


def test_without_numba_one_warning_and_the_reference():
    code = ('import sys; sys.modules["numba"] = None\n'
            'from msbs_core.sim.simulation import Schedule, Simulation\n'
            'sim = Simulation(seed=0)\n'
            'print(sim.engine, sim.plant.engine, len(sim.run(Schedule(0.01)).t))\n')
    run = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120,
                         env={**os.environ, 'PYTHONWARNINGS': 'ignore'})
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ['python', 'python', '10']
    lines = [ln for ln in run.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and 'compiled kernel is not available' in lines[0] and 'reference' in lines[0]


def test_cli_engine_option(capsys):
    out = {}
    for engine in ('kernel', 'python'):
        assert main(['sim', 'step', '--duration', '1.7', '--json', '--engine', engine]) == 0
        out[engine] = json.loads(capsys.readouterr().out)
        assert out[engine]['engine'] == engine
    assert out['kernel']['rmse'] == out['python']['rmse']
