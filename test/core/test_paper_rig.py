"""The shipped, identified paper rig reproduces the paper: Table 3, the 40 mm equilibrium, Earnshaw."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from msbs_core.rig import load_rig
from msbs_core.rig.paper import MODEL_MASS, load_table3

#: the one entry read as a misprint: dI7 dFX prints -146.255, its mirror entries read 146.225
MISPRINT = (13, 0, -146.225)


@pytest.fixture(scope='module')
def rig():
    return load_rig()


@pytest.fixture(scope='module')
def tables(rig):
    published = load_table3().paper.copy()
    computed = rig.derivative_table().paper
    return computed, published


def test_equilibrium_is_40_mm_below_the_centre(rig):
    assert rig.mass == pytest.approx(MODEL_MASS)
    eq = rig.equilibrium
    assert abs(eq[2] - (-0.040)) < 0.5e-3, eq
    assert np.all(np.abs(eq[[0, 1]]) < 1e-9) and np.all(np.abs(eq[3:]) < 1e-9)
    # it is an equilibrium: magnetic wrench balances the weight
    residual = rig.wrench_pose6(eq, np.zeros(8)) + rig.weight()
    assert np.all(np.abs(residual[:3]) < 1e-9 * rig.mass * rig.gravity), residual


def test_table3_zero_entries_signs_and_values(tables):
    computed, published = tables
    zero = published == 0
    assert zero.sum() == 27 and (~zero).sum() == 57
    assert np.abs(computed[zero]).max() < 0.01, np.abs(computed[zero]).max()
    assert np.all(np.sign(computed[~zero]) == np.sign(published[~zero]))
    corrected = published.copy()
    corrected[MISPRINT[0], MISPRINT[1]] = MISPRINT[2]
    rel = np.abs(computed[~zero] - corrected[~zero]) / np.abs(corrected[~zero])
    assert rel.max() < 0.02, rel.max()
    # the printed misprint itself is also within 2 %
    assert abs(computed[13, 0] / published[13, 0] - 1) < 0.02


def test_earnshaw_trace_vanishes(rig):
    k = rig.derivative_table().stiffness
    scale = np.abs(np.diag(k)[:3]).max()
    assert abs(np.trace(k[:3, :3])) < 1e-8 * scale


def test_current_rows_are_linear_in_current(rig):
    eq = rig.equilibrium
    w0 = rig.wrench_pose6(eq, np.zeros(8))
    i = np.array([3.0, -2.0, 0.5, 7.0, -1.0, 0.0, 4.0, -6.0])
    g = rig.derivative_table().current_gain
    np.testing.assert_allclose(rig.wrench_pose6(eq, i) - w0, g @ i, rtol=1e-12, atol=1e-15)


def test_state_space_matches_table(rig):
    table = rig.derivative_table()
    a, b = rig.state_space(table)
    assert a.shape == (12, 12) and b.shape == (12, 8)
    np.testing.assert_allclose(a[6, 0] * rig.mass, table.stiffness[0, 0])
    np.testing.assert_allclose(b[9:, :] * np.diag(rig.inertia)[:, None], table.current_gain[3:])


def test_msbs_model_json(tmp_path):
    exe = Path(sys.executable).parent / 'msbs'
    out = subprocess.run([str(exe), 'model', '--json'], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert set(doc['equilibrium']) == {'x', 'y', 'z', 'roll', 'pitch', 'yaw'}
    assert abs(doc['equilibrium']['z'] + 0.040) < 0.5e-3
    d = doc['derivatives']
    assert d['rows'] == ['dX', 'dY', 'dZ', 'dthX', 'dthY', 'dthZ', *(f'dI{i}' for i in range(8))]
    assert d['columns'] == ['dFX', 'dFY', 'dFZ', 'dMX', 'dMY', 'dMZ']
    values = np.array(d['values'])
    assert values.shape == (14, 6)
    np.testing.assert_allclose(values[6], load_table3().paper[6], rtol=0.02)
