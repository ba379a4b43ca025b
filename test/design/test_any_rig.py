"""Any rig: 6, 10 and 12 coils (the 12 without permanent magnets) through the rig model, `msbs model`,
`msbs field` and `msbs sim`; an uncontrollable rig refused naming the missing DOF; the paper rig unchanged."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from msbs_core.control.allocation import Allocator, missing_dofs
from msbs_core.errors import UncontrollableRigError
from msbs_core.paths import default_rig_file
from msbs_core.physics.loop_field import loop_field
from msbs_core.rig import load_rig
from msbs_core.rig.rig_file import load_rig_spec
from msbs_core.sim import experiments as ex
from msbs_core.sim.run_config import load_run_config
from msbs_core.sim.simulation import Simulation

from design.rigs import RIGS

MSBS = str(Path(sys.executable).parent / 'msbs')


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([MSBS, *args], capture_output=True, text=True, timeout=600)


@pytest.mark.parametrize('n', sorted(RIGS))
def test_rig_tables_are_n_plus_6_by_6_and_hold_the_weight(n):
    rig = load_rig(RIGS[n])
    assert rig.n_coils == n
    table = rig.derivative_table()
    assert table.si.shape == (6 + n, 6) and table.paper is None
    eq = rig.equilibrium
    # the operating point holds the weight: magnets (zero current) or the bias currents alone
    w = rig.wrench_pose6(eq, rig.bias_currents) + rig.weight()
    np.testing.assert_allclose(w, 0.0, atol=1e-9 * rig.mass * rig.gravity)
    # each current column against a central difference of the wrench (independent of the table's code path)
    h = 1e-3
    for c in range(n):
        e = np.zeros(n)
        e[c] = h
        d = (rig.wrench_pose6(eq, rig.bias_currents + e) - rig.wrench_pose6(eq, rig.bias_currents - e)) / (2 * h)
        np.testing.assert_allclose(table.current_gain[:, c], d, rtol=1e-7, atol=1e-12)
    assert missing_dofs(table.current_gain) == []
    # Earnshaw: the translational stiffness is trace-free in a current-free region
    assert abs(np.trace(table.stiffness[:3, :3])) < 1e-6 * np.abs(np.diag(table.stiffness)[:3]).max()


def test_rig_of_coils_alone_needs_no_magnet_entries():
    doc = yaml.safe_load(RIGS[12].read_text())
    assert 'permanent_magnets' not in doc['rig']
    rig = load_rig(RIGS[12])
    assert rig.magnet_loops is None and np.abs(rig.bias_currents).max() > 1.0
    assert np.all(np.abs(rig.bias_currents) < rig.max_current)


@pytest.mark.parametrize('n', sorted(RIGS))
def test_model_cli_prints_the_si_table(n):
    run = _cli('model', '--config', str(RIGS[n]), '--json')
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    assert out['n_coils'] == n and np.array(out['derivatives_si']['values']).shape == (6 + n, 6)
    assert out['missing_dofs'] == []
    text = _cli('model', '--config', str(RIGS[n]))
    assert text.returncode == 0 and f'({6 + n} x 6), SI' in text.stdout and 'coil0' in text.stdout


def test_field_cli_on_a_6_coil_rig_equals_the_loop_sum():
    rig = load_rig(RIGS[6])
    run = _cli('field', '--config', str(RIGS[6]), '--at', '0.01', '0.02', '-0.03', '--current-of', 'coil4', '7.5',
               '--json')
    assert run.returncode == 0, run.stderr
    b = np.array(json.loads(run.stdout)['B_T'])
    s = rig.spec
    centers = [c.center for c in s.coils] + [m.center for m in s.magnets]
    # the independent sum: coil 4 at 7.5 A x 255 turns plus the magnets' equivalent loops
    amps = np.zeros(rig.n_coils)
    amps[4] = 7.5 * s.coils[4].turns
    expected = loop_field(np.array([[0.01, 0.02, -0.03]]), rig.sources.centers, rig.sources.axes, rig.sources.radii,
                          np.concatenate([amps, rig.sources.currents[rig.n_coils:]]))[0]
    assert len(centers) == rig.sources.centers.shape[0]
    np.testing.assert_allclose(b, expected, rtol=1e-12)


@pytest.mark.parametrize('n', sorted(RIGS))
def test_sim_step_on_the_rig_holds_and_reports(n):
    cfg = load_run_config(None, {'plant': {'rig_file': str(RIGS[n]), 'table': 'rig'}})
    sim = Simulation(cfg, seed=0)
    assert sim.amplifier.n_coils == n and sim.allocator.n_coils == n
    sched = ex.step_schedule(cfg, sim.spec.equilibrium)
    traj = sim.run(sched)
    assert traj.events == [] and traj.currents.shape[1] == n
    rmse = ex.step_rmse(traj, sched.windows['step'])
    amplitude = dict(zip(rmse, cfg.vector('experiments.step.amplitude')))
    assert all(0 < v < 0.5 * amplitude[k] for k, v in rmse.items()), rmse  # each step followed (RMSE < half of it)
    assert np.abs(traj.currents).max() <= sim.amplifier.limit + 1e-12


def test_sim_cli_with_a_10_coil_rig():
    run = _cli('sim', 'step', '--rig', str(RIGS[10]), '--json', '--duration', '3.5')
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    assert set(out['rmse']) == {'x', 'y', 'z', 'roll', 'pitch', 'yaw'}


@pytest.mark.slow
def test_every_command_takes_the_10_coil_rig(tmp_path):
    rig = load_rig(RIGS[10])
    field = _cli('field', '--config', str(RIGS[10]), '--at', '0', '0', '0', '--current-of', 'coil9', '5', '--json')
    assert field.returncode == 0, field.stderr
    assert set(json.loads(field.stdout)['currents_A']) == set(rig.coil_names) and len(rig.coil_names) == 10
    design = _cli('design', '--config', str(RIGS[10]), '--json')
    assert design.returncode == 0, design.stderr
    report = json.loads(design.stdout)
    assert report['n_coils'] == 10 and all(report['authority'][k] > 0 for k in ('fx', 'fy', 'fz', 'mx', 'my', 'mz'))
    run_cfg = tmp_path / 'run10.yaml'
    run_cfg.write_text(f'plant:\n  rig_file: {RIGS[10]}\n  table: rig\n')
    sim = _cli('sim', 'step', '--config', str(run_cfg), '--json', '--duration', '3.5')
    assert sim.returncode == 0, sim.stderr
    # msbs identify fits the paper's symmetric 8-coil layout only: a table of 10 current rows is refused, one line
    doc = yaml.safe_load((default_rig_file().parent / 'paper_table3.yaml').read_text())
    doc['rows'].update({'dI8': [0.0] * 6, 'dI9': [0.0] * 6})
    table = tmp_path / 'table10.yaml'
    table.write_text(yaml.safe_dump(doc))
    ident = _cli('identify', '--table', str(table))
    assert ident.returncode == 2 and len(ident.stderr.strip().splitlines()) == 1, ident.stderr
    assert '10 current rows' in ident.stderr and "paper's 8-coil table" in ident.stderr


def _one_magnet_rig(tmp_path: Path) -> Path:
    """The paper rig with one model magnet on the CoM: axisymmetric about z, so no coil can turn it in yaw."""
    doc = yaml.safe_load(default_rig_file().read_text())
    m = doc['rig']['model']
    m['magnets'] = [dict(m['magnets'][0], center=[0, 0, 0], outer_diameter='50 mm')]
    m['equilibrium_guess'] = [0, 0, -0.02]
    p = tmp_path / 'one_magnet.yaml'
    p.write_text(yaml.safe_dump(doc))
    return p


def test_uncontrollable_rig_is_refused_naming_the_missing_dof(tmp_path):
    path = _one_magnet_rig(tmp_path)
    rig = load_rig(path)
    assert missing_dofs(rig.derivative_table().current_gain) == ['mz']
    with pytest.raises(UncontrollableRigError, match='produce no mz'):
        Allocator(rig.derivative_table().current_gain, 20.0)
    run = _cli('sim', 'step', '--rig', str(path))
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and 'produce no mz' in lines[0] and str(path) in lines[0], run.stderr
    model = _cli('model', '--config', str(path))
    assert model.returncode == 0 and 'not controllable' in model.stdout and 'no mz' in model.stdout


def test_missing_dofs_names_a_combination():
    B = np.random.default_rng(0).normal(size=(6, 8))
    d = np.array([1.0, 0, 0, 0, 1.0, 0]) / np.sqrt(2)
    B = B - np.outer(d, d @ B)  # nothing along fx + my
    assert missing_dofs(B) == ['1.00 fx +1.00 my']


def test_paper_table_with_other_coil_counts_is_refused():
    cfg = load_run_config(None, {'plant': {'rig_file': str(RIGS[6])}})
    with pytest.raises(Exception, match="plant.table.*8 coils.*6 coils"):
        Simulation(cfg)


def test_rig_file_coils_may_carry_all_their_data():
    doc = yaml.safe_load(RIGS[6].read_text())
    em = doc['rig']['electromagnets']
    for c in em['coils']:
        c.update(radius=em['radius'], turns=em['turns'], max_current=em['max_current'])
    for k in ('radius', 'turns', 'max_current'):
        em.pop(k)
    spec = load_rig_spec_from(doc)
    assert spec.coils[3].turns == 255 and spec.coils[3].max_current == 40.0


def load_rig_spec_from(doc):
    from msbs_core.rig.rig_file import parse_rig
    return parse_rig(doc, 'inline')


def test_a_coil_without_turns_anywhere_is_named(tmp_path):
    doc = yaml.safe_load(RIGS[6].read_text())
    doc['rig']['electromagnets'].pop('turns')
    p = tmp_path / 'r.yaml'
    p.write_text(yaml.safe_dump(doc))
    with pytest.raises(Exception, match=r'rig.electromagnets.coils\[0\].turns: missing'):
        load_rig_spec(p)
