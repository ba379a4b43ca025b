"""`msbs design`: the LP authority against a closed form, capacity and holding power by hand, the energy balance
of the supply, the voltage limit in the loop, the JSON contract and the figures."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from msbs_core.control.allocation import WRENCH_NAMES
from msbs_core.design.report import Built, Design, electrical_series, evaluate, holding_currents, lp_authority, to_json
from msbs_core.paths import default_rig_file

from design.rigs import RIGS

MSBS = str(Path(sys.executable).parent / 'msbs')


def test_lp_authority_of_independent_coil_pairs():
    # coil j and j + 6 push only wrench component j: the best pure wrench j is both at the limit with their signs
    g, h = np.arange(1.0, 7.0), -np.arange(2.0, 8.0) / 10
    B = np.hstack([np.diag(g), np.diag(h)])
    lim = np.full(12, 3.0)
    a = lp_authority(B, -lim, lim)
    np.testing.assert_allclose(a[:, 1], 3.0 * (np.abs(g) + np.abs(h)), rtol=1e-9)
    np.testing.assert_allclose(a[:, 0], -3.0 * (np.abs(g) + np.abs(h)), rtol=1e-9)
    # a bias current uses up part of the range: +5 A on coil 0 of a 10 A limit
    low, high = -10.0 - np.eye(12)[0] * 5, 10.0 - np.eye(12)[0] * 5
    a = lp_authority(B, low, high)
    assert a[0, 1] == pytest.approx(5.0 * g[0] + 10.0 * abs(h[0]))


@pytest.fixture(scope='module')
def paper():
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        yield Built(Design(), d)


def test_capacity_is_where_the_first_coil_reaches_its_limit(paper):
    r = evaluate(Design(), sections=('holding',))
    for j, axis in enumerate(WRENCH_NAMES):
        for sign, key in ((1.0, 'capacity_positive'), (-1.0, 'capacity_negative')):
            load = np.eye(6)[j] * r[key][axis]
            i = holding_currents(paper, load)
            assert np.abs(i).max() == pytest.approx(paper.limit, rel=1e-12)
            assert np.sign(r[key][axis]) == sign
    # the LP authority can only beat the controller's minimum-norm allocation
    a = evaluate(Design(), sections=('authority',), with_map=False)['authority']
    assert all(a[k] >= r['capacity'][k] * (1 - 1e-9) for k in WRENCH_NAMES)


def test_holding_power_is_i2r_of_the_minimum_norm_currents(paper):
    r = evaluate(Design(), sections=('holding',))
    B = paper.spec.table.current_gain
    i = np.linalg.lstsq(B, -np.array([1.0, 0, 0, 0, 0, 0]), rcond=None)[0]  # min-norm solution, another route
    assert r['power_at_1N_drag_W'] == pytest.approx(float(np.sum(paper.resistance * i * i)), rel=1e-10)
    np.testing.assert_allclose(B @ holding_currents(paper, [0.3, -0.1, 0.2, 0.001, 0, -0.002]),
                               -np.array([0.3, -0.1, 0.2, 0.001, 0, -0.002]), atol=1e-12)


def test_supply_energy_is_heat_plus_magnetic_energy():
    rng = np.random.default_rng(3)
    i = np.cumsum(rng.normal(size=(500, 3)), axis=0)
    r, ell, dt = np.array([1.9, 2.1, 0.5]), np.array([0.015, 0.01, 0.03]), 1e-3
    v, p, heat = electrical_series(i, dt, r, ell)
    energy = p.sum(axis=0) * dt
    np.testing.assert_allclose(energy, heat.sum(axis=0) + 0.5 * ell * i[-1] ** 2, rtol=1e-9)
    # the voltage takes each period's current exactly along the RL response
    c = np.exp(-dt * r / ell)
    np.testing.assert_allclose(i[1:], v[1:] / r + (i[:-1] - v[1:] / r) * c, rtol=1e-9, atol=1e-9)


def _rig_with(tmp_path: Path, **em) -> Path:
    doc = yaml.safe_load(default_rig_file().read_text())
    doc['rig']['electromagnets'].update(em)
    p = tmp_path / 'rig.yaml'
    p.write_text(yaml.safe_dump(doc))
    return p


def test_voltage_limit_caps_the_step_experiment(tmp_path):
    free = evaluate(Design(), sections=('dynamic',), experiments=('step',))
    assert free['dynamic']['step']['peak_voltage_V'] > 150.0
    capped = evaluate(Design(rig_file=str(_rig_with(tmp_path, supply_voltage='120 V'))), sections=('dynamic',),
                      experiments=('step',))
    assert capped['dynamic']['step']['peak_voltage_V'] <= 120.0 * (1 + 1e-9)
    assert capped['step_rmse']['z'] > free['step_rmse']['z']  # the slew limit costs tracking


def test_a_voltage_limit_that_never_binds_changes_nothing(tmp_path):
    free = evaluate(Design(), sections=('dynamic',), experiments=('step',))
    high = evaluate(Design(rig_file=str(_rig_with(tmp_path, supply_voltage='10 kV'))), sections=('dynamic',),
                    experiments=('step',))
    assert high['step_rmse'] == free['step_rmse']
    assert high['dynamic']['step']['rms_current_A'] == free['dynamic']['step']['rms_current_A']


@pytest.mark.slow
def test_design_json_and_figures(tmp_path):
    run = subprocess.run([MSBS, 'design', '--json', '--plot', str(tmp_path / 'fig')], capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    for name in ('authority', 'capacity', 'authority_map_min'):
        assert set(out[name]) == set(WRENCH_NAMES) and all(v > 0 for v in out[name].values())
    assert out['power_at_1N_drag_W'] > 0 and out['dynamic']['step']['peak_supply_power_W'] > 0
    assert out['stability']['n_unstable'] >= 1 and set(out['stability']['pd']) == {'x', 'y', 'z', 'roll', 'pitch',
                                                                                     'yaw'}
    assert set(out['step_rmse']) == {'x', 'y', 'z', 'roll', 'pitch', 'yaw'}
    for png in ('authority_map.png', 'holding_power.png', 'step_supply_power.png'):
        data = (tmp_path / 'fig' / png).read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 10_000


def test_design_of_a_12_coil_rig_without_magnets_pays_for_the_weight():
    r = to_json(evaluate(Design(rig_file=str(RIGS[12])), sections=('holding', 'authority'), with_map=False))
    assert r['n_coils'] == 12 and r['power_at_rest_W'] > 10.0  # the bias currents hold the weight
    assert all(v > 0 for v in r['capacity'].values())


def test_design_refuses_an_uncontrollable_rig_in_one_line(tmp_path):
    doc = yaml.safe_load(default_rig_file().read_text())
    m = doc['rig']['model']
    m['magnets'] = [dict(m['magnets'][0], center=[0, 0, 0], outer_diameter='50 mm')]
    m['equilibrium_guess'] = [0, 0, -0.02]
    p = tmp_path / 'one.yaml'
    p.write_text(yaml.safe_dump(doc))
    run = subprocess.run([MSBS, 'design', '--config', str(p)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 2 and len(run.stderr.strip().splitlines()) == 1 and 'produce no mz' in run.stderr
