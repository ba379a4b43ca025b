"""Geometry identification: the table of a symmetric layout, recovery of a synthetic geometry, the paper fit."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from msbs_core.errors import InputError
from msbs_core.rig.identify import (
    PAPER_START,
    PARAMETERS,
    CoilGroup,
    SymmetricGeometry,
    derivative_table,
    get_parameter,
    identify,
    table_residuals,
    with_parameters,
)
from msbs_core.rig.paper import load_table3

from msbs_core import units

SYNTHETIC = SymmetricGeometry(pm_half_separation=0.200, magnet_half_spacing=0.030, magnet_offset_z=0.002,
                              upper=CoilGroup(x=0.105, y=0.090, z=0.190, polarity=-1.0),
                              lower=CoilGroup(x=0.090, y=0.100, z=-0.175, polarity=1.0))
FREE9 = ('pm_half_separation', 'magnet_half_spacing', 'magnet_offset_z',
         'upper.x', 'upper.y', 'upper.z', 'lower.x', 'lower.y', 'lower.z')


def _balanced(g: SymmetricGeometry) -> SymmetricGeometry:
    """The same layout with the mass its magnets hold at equilibrium_z (so the weight constraint is exact)."""
    _, w0 = derivative_table(g)
    return dataclasses.replace(g, mass=w0[2] / g.gravity)


def test_table_converges_and_obeys_earnshaw_and_symmetry():
    t3, w0 = derivative_table(SYNTHETIC, step=2e-3, levels=3)
    t4, _ = derivative_table(SYNTHETIC, step=1e-3, levels=4)
    pose = np.abs(t3[:6]).max()
    assert np.abs(t3[:6] - t4[:6]).max() < 1e-9 * pose
    assert abs(t3[0, 0] + t3[1, 1] + t3[2, 2]) < 1e-9 * pose  # Earnshaw: div F = 0 in a current-free region
    assert np.allclose(w0[[0, 1, 3, 4, 5]], 0.0, atol=1e-12)
    # yaw is neutral in the axisymmetric magnets' field; the mirror images have the mirrored wrench
    assert np.abs(t3[5]).max() < 1e-9 * pose
    mirror_y = np.array([1, -1, 1, -1, 1, -1])  # polar F, pseudo M under y -> -y
    mirror_x = np.array([-1, 1, 1, 1, -1, -1])
    for base in (6, 10):
        assert np.allclose(t3[base + 1], t3[base] * mirror_y, rtol=1e-12, atol=1e-15)
        assert np.allclose(t3[base + 3], t3[base] * mirror_x, rtol=1e-12, atol=1e-15)
        assert np.allclose(t3[base + 2], t3[base] * mirror_x * mirror_y, rtol=1e-12, atol=1e-15)


def test_current_rows_are_linear_in_turns():
    t1, _ = derivative_table(SYNTHETIC)
    t2, _ = derivative_table(dataclasses.replace(SYNTHETIC, turns_factor=2.0))
    assert np.allclose(t2[6:], 2.0 * t1[6:], rtol=1e-13)
    assert np.allclose(t2[:6], t1[:6], rtol=1e-12, atol=1e-12)


def test_recovers_a_synthetic_geometry_from_its_own_table():
    truth = _balanced(SYNTHETIC)
    target, _ = derivative_table(truth)
    start = with_parameters(truth, FREE9, [0.21, 0.027, 0.0, 0.095, 0.095, 0.185, 0.095, 0.095, -0.185])
    result = identify(target, start, free=FREE9)
    for name in FREE9:
        assert get_parameter(result.geometry, name) == pytest.approx(get_parameter(truth, name), abs=1e-7), name
    assert np.abs(result.relative).max() < 1e-6
    assert abs(result.weight_error) < 1e-8
    assert result.equilibrium_z == pytest.approx(truth.equilibrium_z, abs=1e-7)


def test_recovers_tilted_axes_and_a_turns_factor():
    """All 14 parameters at once (coil axes tilted, 10 % more ampere-turns), from an upright round start."""
    truth = _balanced(dataclasses.replace(
        SYNTHETIC, turns_factor=1.1, upper=dataclasses.replace(SYNTHETIC.upper, ax=0.05, ay=-0.03),
        lower=dataclasses.replace(SYNTHETIC.lower, ax=-0.02, ay=0.04)))
    target, _ = derivative_table(truth)
    start = with_parameters(truth, PARAMETERS, [0.21, 0.027, 0.0, 1.0, 0.095, 0.095, 0.185, 0.0, 0.0,
                                                0.095, 0.095, -0.185, 0.0, 0.0])
    result = identify(target, start, free=PARAMETERS)
    for name in PARAMETERS:
        assert get_parameter(result.geometry, name) == pytest.approx(get_parameter(truth, name), abs=1e-6), name
    assert np.abs(result.relative).max() < 1e-6


def test_fit_moves_away_from_a_wrong_start():
    """The residual really depends on the parameters: a wrong start is far off before the fit."""
    truth = _balanced(SYNTHETIC)
    target, _ = derivative_table(truth)
    start = with_parameters(truth, FREE9, [0.21, 0.027, 0.0, 0.095, 0.095, 0.185, 0.095, 0.095, -0.185])
    before = table_residuals(derivative_table(start)[0], target)
    assert np.abs(before).max() > 0.05


def test_paper_table3_is_reproduced_by_the_identified_layout():
    table3 = load_table3()
    result = identify(table3.si, PAPER_START, free=FREE9)
    g = result.geometry
    fitted = units.si_table_to_paper(result.table)
    printed = table3.paper
    zero = printed == 0
    assert zero.sum() == 27 and (~zero).sum() == 57
    assert np.abs(fitted[zero]).max() < 0.01
    assert np.all(np.sign(fitted[~zero]) == np.sign(printed[~zero]))
    assert np.abs(fitted[~zero] / printed[~zero] - 1).max() < 0.02
    assert g.mass == pytest.approx(0.88647)
    assert abs(result.equilibrium_z - (-0.040)) < 0.5e-3
    # the layout: coils at (+-95, +-95, +-185) mm, outside a 33 cm high test section
    for grp, z in ((g.upper, 0.185), (g.lower, -0.185)):
        assert grp.x == pytest.approx(0.095, abs=1e-3) and grp.y == pytest.approx(0.095, abs=1e-3)
        assert grp.z == pytest.approx(z, abs=1e-3)
        assert abs(grp.z) - 0.010 > 0.165  # coil half-thickness 10 mm


def test_paper_fit_needs_no_extra_turns_factor():
    """Hypothesis 'the paper used N^2 I' is refuted: with the factor free, it fits to 1 within 1 %."""
    result = identify(load_table3().si, PAPER_START, free=(*FREE9, 'turns_factor'))
    assert result.geometry.turns_factor == pytest.approx(1.0, abs=0.01)
    wrong = dataclasses.replace(result.geometry, turns_factor=255.0)
    rel = table_residuals(derivative_table(wrong)[0], load_table3().si)
    assert np.abs(rel[6:]).min() > 100


def test_bad_input_is_refused():
    with pytest.raises(InputError, match='unknown geometry parameter'):
        identify(np.ones((14, 6)), PAPER_START, free=('upper.w',))
    with pytest.raises(InputError, match='14x6'):
        identify(np.ones((13, 6)), PAPER_START)
    assert 'upper.ax' in PARAMETERS
