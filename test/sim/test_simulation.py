"""The closed loop: regulation, determinism, component-by-component parity, the paper's experiments, the CLI."""
from __future__ import annotations

import json

import numpy as np
import pytest
from msbs_core.cli.main import main
from msbs_core.rig.paper import STEP_RMSE
from msbs_core.sim import experiments as ex
from msbs_core.sim.builders import current_limit
from msbs_core.sim.run_config import load_run_config
from msbs_core.sim.simulation import Schedule, Simulation, component_seeds


@pytest.fixture(scope='module')
def step_run():
    sim = Simulation(seed=0)
    sched = ex.step_schedule(sim.config, sim.spec.equilibrium)
    return sim, sched, sim.run(sched)


def test_holds_setpoint_without_noise_or_load():
    sim = Simulation(noise=False)
    eq = sim.spec.equilibrium
    traj = sim.run(Schedule(2.0))
    assert np.abs(traj.pose - eq).max() < 1e-9
    # a displaced setpoint, settled: the stiffness feed-forward makes the steady state exact.  One rotation axis
    # only: the controller works on roll-pitch-yaw, the table on the rotation vector; they differ at second
    # order when several angles are non-zero (measured: 4.6e-7 m for 10-30 mrad on all three)
    sp = eq + np.array([0.002, -0.001, 0.003, 0.0, -0.02, 0.0])
    traj = sim.run(Schedule(3.0, setpoints=[(0.0, sp)]))
    late = traj.t >= 2.0
    assert not traj.events
    assert np.abs(traj.pose[late] - sp).max() < 1e-9


def test_same_seed_bit_identical_different_seed_different_noise(step_run):
    _sim, sched, _traj = step_run
    short = Schedule(1.0, setpoints=sched.setpoints[:2])
    a = Simulation(seed=5).run(short)
    b = Simulation(seed=5).run(short)
    c = Simulation(seed=6).run(short)
    for name in ('pose', 'measured', 'demand', 'currents', 'estimate'):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    # quantised at 1 um with 2 um noise, some samples coincide by chance; most must not
    assert np.mean(a.measured[:, 0] == c.measured[:, 0]) < 0.4
    assert not np.array_equal(a.pose, c.pose)


def test_components_stepped_one_by_one_reproduce_the_run():
    """What a ROS graph does (one component per node, public numpy API, period order of src/msbs_core/docs/loop.md)."""
    cfg = load_run_config()
    sim = Simulation(cfg, seed=3)
    eq = sim.spec.equilibrium
    sp = eq + np.array([0.001, 0, 0, 0, 0.01, 0])
    sched = Schedule(0.5, setpoints=[(0.1, sp)], wrenches=[(0.2, np.array([0.3, 0, 0, 0, 0, 0]))])
    ref = sim.run(sched)

    parts = Simulation(cfg, seed=99)  # fresh components; reseed the sensor from the run seed as a node would
    parts.sensor.reset(component_seeds(3)['sensor'])
    parts.controller.reset()
    parts.amplifier.reset()
    parts.plant.reset()
    parts.controller.set_setpoint(sp, 0.1)
    parts.plant.set_external_wrench(np.array([0.3, 0, 0, 0, 0, 0]), 0.2)
    poses, currents = [], []
    for k in range(500):
        t = k * parts.dt
        pose = parts.plant.pose6()
        y = parts.sensor.sample(t, pose)
        u, _, _ = parts.controller.step(t, y)
        i = parts.amplifier.step(u)
        parts.plant.step(parts.dt, i)
        poses.append(pose)
        currents.append(i)
    np.testing.assert_array_equal(np.array(poses), ref.pose)
    np.testing.assert_array_equal(np.array(currents), ref.currents)


def test_step_rmse_within_factor_two_of_the_paper(step_run):
    _sim, sched, traj = step_run
    # at the rig's 20 A the z and yaw steps' first milliseconds saturate (uniform scaling keeps the direction)
    assert not traj.events and 0 < traj.saturated.sum() < 0.01 * len(traj.t)
    assert np.abs(traj.currents).max() <= current_limit(_sim.config)
    rmse = ex.step_rmse(traj, sched.windows['step'])
    for k, v in rmse.items():
        assert 0.5 < v / STEP_RMSE[k] < 2.0, (k, v, STEP_RMSE[k])
    # the figure is set by the steps and the loop dynamics, not by the noise: without noise it barely moves
    quiet = Simulation(noise=False).run(sched)
    rq = ex.step_rmse(quiet, sched.windows['step'])
    for k in rmse:
        assert rq[k] == pytest.approx(rmse[k], rel=0.02)


def test_drag_estimate_within_one_percent():
    sim = Simulation(seed=1)
    sched = ex.drag_schedule(sim.config)
    traj = sim.run(sched)
    rows = ex.drag_analysis(traj, sched.windows['drag'], sim.spec.table.stiffness, sim.spec.table.current_gain,
                            sim.design.inertia6, sim.spec.equilibrium)
    assert len(rows) == 5
    for r in rows:
        assert abs(r['estimated'] - r['applied']) < 0.01 * r['applied'], r
        # Fig. 15: the axial command carries the drag, the others stay near zero
        assert r['commands'][0] == pytest.approx(-r['applied'], rel=0.05)
        assert max(abs(c) for c in r['commands'][1:3]) < 0.01 * r['applied']


def test_balance_calibration_on_unseen_loads():
    cfg = load_run_config(overrides={'experiments': {'calibrate': {'fit_loads': 12, 'test_loads': 5,
                                                                   'average': 0.3}}})
    sim = Simulation(cfg, seed=2)
    sched = ex.calibration_schedule(cfg, sim.experiment_rng)
    traj = sim.run(sched)
    # a load change may saturate the coils for a few periods (20 A), never inside an averaging window
    averaged = np.any([traj.window(t0, t1) for _lo, t0, t1, _kind in sched.windows['loads']], axis=0)
    assert not (traj.saturated & averaged).any()
    fs = np.array(cfg.vector('experiments.calibrate.full_scale'))
    cal = ex.calibration_analysis(traj, sched.windows['loads'], fs)
    assert cal['n_test'] == 5
    assert max(cal['max_abs_error_pct_fs'].values()) < 1.0  # measured 0.51 (Mz) with these short windows
    # a calibration fitted on a wrong (scrambled) set of loads fails the check: the test can fail
    loads = sched.windows['loads']
    scrambled = [(loads[(n + 1) % 12][0] if kind == 'fit' else lo, t0, t1, kind)
                 for n, (lo, t0, t1, kind) in enumerate(loads)]
    bad = ex.calibration_analysis(traj, scrambled, fs)
    assert max(bad['max_abs_error_pct_fs'].values()) > 10


def test_gravity_calibration_by_pitching():
    sim = Simulation(seed=4)
    sched = ex.gravity_calibration_schedule(sim.config, sim.spec.equilibrium)
    traj = sim.run(sched)
    g = ex.gravity_calibration_analysis(traj, sched.windows['pitch'], sim.spec.table.stiffness,
                                        sim.spec.table.current_gain, sim.spec.mass * sim.spec.gravity,
                                        sim.spec.equilibrium)
    assert g['scale'] == pytest.approx(1.0, abs=2e-3)
    assert abs(g['offset_N']) < 2e-3
    assert max(abs(k) for k in g['known_axial_N']) > 1.0  # 8 deg of pitch: 1.2 N of axial load


def test_cli_step_and_drag_json(capsys, tmp_path):
    png = tmp_path / 'step.png'
    assert main(['sim', 'step', '--json', '--duration', '3.5', '--plot', str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out['rmse']) == {'x', 'y', 'z', 'roll', 'pitch', 'yaw'}
    assert all(v > 0 for v in out['rmse'].values())
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert main(['sim', 'drag', '--json', '--duration', '4', '--seed', '3']) == 0
    out = json.loads(capsys.readouterr().out)
    assert [round(d['applied'], 6) for d in out['drag']] == [0.2, 0.4, 0.6, 0.8, 1.0]
    assert all(abs(d['estimated'] - d['applied']) < 0.01 * d['applied'] for d in out['drag'])


def test_cli_bad_config_is_one_line_error(capsys, tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('control:\n  bandwidth_hz: fast\n')
    assert main(['sim', 'step', '--config', str(bad)]) == 2
    err = capsys.readouterr().err
    assert 'control.bandwidth_hz' in err and 'finite number' in err and 'Traceback' not in err
