"""Permanent magnets as equivalent coils (issue 2, physics item 2: Eq. 12, Table 2, the stacked current sheet)."""
from __future__ import annotations

import magpylib
import numpy as np
import pytest
from msbs_core.errors import InputError
from msbs_core.physics.loop_field import loop_field
from msbs_core.physics.magnets import (
    axial_field_exact,
    equivalent_current,
    one_loop_cost,
    one_loop_magnet,
    one_loop_radius,
    stacked_magnet,
)
from msbs_core.rig.paper import LARGE_MAGNET, SMALL_MAGNET
from msbs_core.units import MU0
from msbs_testing.loop_reference import MU0_FIX, unit
from numpy.testing import assert_allclose

#: SmCo, section 3.1
LARGE = {'outer_diameter': 0.150, 'inner_diameter': 0.050, 'thickness': 0.025, 'remanence': 1.066}
#: NdFeB, section 3.1 (Table 2's 1.35 T is a misprint, see below)
SMALL = {'outer_diameter': 0.035, 'inner_diameter': 0.0, 'thickness': 0.040, 'remanence': 1.39}


def five_significant(x: float) -> str:
    return f'{x:.4e}'


def test_table2_currents_to_five_significant_figures():
    """Table 2: 2.1207e4 A (large SmCo, 1.066 T, 25 mm) and 4.4245e4 A (small NdFeB, 40 mm, N = 1)."""
    assert five_significant(equivalent_current(1.066, 0.025, 1)) == '2.1207e+04'
    assert five_significant(equivalent_current(1.39, 0.040, 1)) == '4.4245e+04'


def test_table2_small_magnet_remanence_misprint():
    """Table 2 prints 1.35 T for the small magnet, but 4.4245e4 A needs section 3.1's 1.39 T."""
    assert five_significant(equivalent_current(1.35, 0.040)) == '4.2972e+04'
    assert five_significant(equivalent_current(1.35, 0.040)) != '4.4245e+04'
    # the remanence that reproduces the printed current, to the printed 5 figures
    assert_allclose(4.4245e4 * MU0 / 0.040, 1.39, atol=5e-5)


def test_paper_rig_constants_agree():
    """msbs_core.rig.paper's Table 2 entries are what Eq. 12 gives."""
    for spec in (LARGE_MAGNET, SMALL_MAGNET):
        current = equivalent_current(spec['remanence'], spec['thickness'], spec['turns'])
        assert_allclose(current, spec['current'], rtol=5e-5)
        assert_allclose(2 * one_loop_radius(spec['outer_diameter'], spec['inner_diameter']), spec['coil_diameter'],
                        rtol=1e-15)


def test_equivalent_current_turns_and_polarity():
    i1 = equivalent_current(1.066, 0.025)
    assert_allclose(equivalent_current(1.066, 0.025, turns=255) * 255, i1, rtol=1e-15)
    assert equivalent_current(-1.066, 0.025) == -i1
    assert_allclose(i1, 1.066 * 0.025 / (4e-7 * np.pi), rtol=1e-15)


@pytest.mark.parametrize(('args', 'word'), [((1.066, 0.0), 'thickness'), ((1.066, -0.01), 'thickness'),
                                            ((float('nan'), 0.025), 'remanence'), ((1.066, 0.025, 0), 'turns'),
                                            ((1.066, 0.025, 2.5), 'turns'), ((1.066, 0.025, True), 'turns')])
def test_equivalent_current_rejects_bad_input(args, word):
    with pytest.raises(InputError, match=word):
        equivalent_current(*args)


def test_one_loop_models_of_table2():
    """Large ring: one loop of 100 mm diameter (mean of 150 and 50); small disc: its own 35 mm; N I = Br t / mu0."""
    c, n = np.array([0.0, 0.0, 0.2]), unit([0.0, 0.1, -1.0])
    large = one_loop_magnet(c, n, **LARGE)
    small = one_loop_magnet(c, n, **SMALL)
    assert len(large) == len(small) == 1
    assert_allclose(large.radii, [0.050], rtol=1e-15)
    assert_allclose(small.radii, [0.0175], rtol=1e-15)
    assert_allclose(large.currents, [2.1207e4], rtol=5e-5)
    assert_allclose(small.currents, [4.4245e4], rtol=5e-5)
    assert_allclose(large.centers, [c], rtol=0, atol=0)
    assert_allclose(large.axes, [n], rtol=1e-15)


@pytest.mark.parametrize('spec', [LARGE, SMALL], ids=['large_ring', 'small_disc'])
@pytest.mark.parametrize('rule', ['midpoint', 'gauss'])
def test_stacked_magnet_layout(spec, rule):
    """Sheets over the thickness: outer +Br t/mu0 in total, inner (ring) the opposite, centred on the magnet;
    the dipole moment is the magnet's, Br V / mu0."""
    c, n = np.array([0.01, -0.02, 0.1]), unit([0.2, 0.0, 1.0])
    s = stacked_magnet(c, n, **spec, n_layers=8, rule=rule)
    ring = spec['inner_diameter'] > 0
    assert len(s) == (16 if ring else 8)
    total = spec['remanence'] * spec['thickness'] / MU0
    outer = s.radii == spec['outer_diameter'] / 2
    assert_allclose(s.currents[outer].sum(), total, rtol=1e-14)
    if ring:
        assert_allclose(s.currents[~outer].sum(), -total, rtol=1e-14)
        assert_allclose(s.radii[~outer], spec['inner_diameter'] / 2, rtol=1e-15)
    assert_allclose(s.centers.mean(axis=0), c, rtol=0, atol=1e-15)  # symmetric about the mid-plane
    offsets = (s.centers - c) @ n
    assert np.all(np.abs(offsets) < spec['thickness'] / 2)
    assert_allclose(s.axes, np.tile(n, (len(s), 1)), rtol=1e-15)
    volume = np.pi / 4 * (spec['outer_diameter'] ** 2 - spec['inner_diameter'] ** 2) * spec['thickness']
    assert_allclose(np.sum(s.currents * np.pi * s.radii**2), spec['remanence'] * volume / MU0, rtol=1e-14)


@pytest.mark.parametrize('spec', [LARGE, SMALL], ids=['large_ring', 'small_disc'])
def test_stacked_magnet_converges_to_exact_axial_field(spec):
    """Midpoint sheets converge as 1/n^2 to the closed-form axial field; 16 Gauss layers reach 1e-12."""
    d = spec['thickness'] / 2 + np.geomspace(1e-3, 1.0, 40)
    z = np.concatenate([d, -d])
    exact = axial_field_exact(z, **spec)
    pts = np.zeros((z.size, 3))
    pts[:, 2] = z

    def axial(ls):
        return loop_field(pts, ls.centers, ls.axes, ls.radii, ls.currents)[:, 2]

    o, n = np.zeros(3), np.array([0.0, 0.0, 1.0])
    e8 = np.max(np.abs(axial(stacked_magnet(o, n, **spec, n_layers=8)) - exact) / np.abs(exact))
    e16 = np.max(np.abs(axial(stacked_magnet(o, n, **spec, n_layers=16)) - exact) / np.abs(exact))
    assert 3.5 < e8 / e16 < 4.5
    g = axial(stacked_magnet(o, n, **spec, n_layers=16, rule='gauss'))
    assert_allclose(g, exact, rtol=1e-12)


def test_axial_field_exact_against_magpylib_and_inside():
    """The closed-form axial field against magpylib's Cylinder / CylinderSegment magnets, outside and inside."""
    z = np.concatenate([np.linspace(-0.3, 0.3, 61), [0.0, 1.0, -5.0]])
    pts = np.zeros((z.size, 3))
    pts[:, 2] = z
    disc = magpylib.magnet.Cylinder(dimension=(SMALL['outer_diameter'], SMALL['thickness']),
                                    polarization=(0, 0, SMALL['remanence']))
    ring = magpylib.magnet.CylinderSegment(dimension=(LARGE['inner_diameter'] / 2, LARGE['outer_diameter'] / 2,
                                                      LARGE['thickness'], 0, 360),
                                           polarization=(0, 0, LARGE['remanence']))
    for spec, mag in ((SMALL, disc), (LARGE, ring)):
        ref = mag.getB(pts)[:, 2]  # a magnet's B scales with its polarization, not with mu0: no MU0_FIX
        assert_allclose(axial_field_exact(z, **spec), ref, rtol=1e-9, atol=1e-12)


def test_stacked_ring_off_axis_against_magpylib():
    """Off the axis, outside the ring magnet: 48 Gauss layers per sheet vs magpylib's CylinderSegment."""
    rng = np.random.default_rng(2)
    th = rng.uniform(0, np.pi, 300)
    r = rng.uniform(0.12, 0.4, 300)
    pts = np.c_[r * np.sin(th) * np.cos(th * 7), r * np.sin(th) * np.sin(th * 7), r * np.cos(th)]
    ring = magpylib.magnet.CylinderSegment(dimension=(LARGE['inner_diameter'] / 2, LARGE['outer_diameter'] / 2,
                                                      LARGE['thickness'], 0, 360),
                                           polarization=(0, 0, LARGE['remanence']))
    s = stacked_magnet(np.zeros(3), [0, 0, 1], **LARGE, n_layers=48, rule='gauss')
    b = loop_field(pts, s.centers, s.axes, s.radii, s.currents)
    ref = ring.getB(pts)
    err = np.linalg.norm(b - ref, axis=1) / np.linalg.norm(ref, axis=1)
    assert err.max() < 1e-9, f'{err.max():.3e}'
    assert MU0_FIX != 1.0  # (reminder that loop fields, unlike magnet fields, would need the mu0 fix)


def test_one_loop_cost_reports_the_known_limits():
    """Far away the disc's one loop is exact (same dipole moment) and the ring's is half (mean-diameter loop,
    no inner sheet); near the face the one-loop model is tens of percent off; the stacked model is exact."""
    far = np.array([2.0, 5.0])
    disc = one_loop_cost(**SMALL, distances=np.r_[0.03, 0.05, far])
    ring = one_loop_cost(**LARGE, distances=np.r_[0.04, 0.08, far])
    assert np.all(np.abs(disc.stacked_error) < 1e-12) and np.all(np.abs(ring.stacked_error) < 1e-12)
    assert np.all(np.abs(disc.one_loop_error[-2:]) < 1e-3)
    assert_allclose(ring.one_loop_error[-2:], -0.5, atol=2e-3)
    assert abs(disc.one_loop_error[0]) > 0.1  # 10 mm from the face of the 35 x 40 mm disc
    assert_allclose(disc.one_loop_vs_stacked, (disc.one_loop - disc.stacked) / np.abs(disc.stacked), rtol=1e-15)
    assert disc.distance.shape == disc.exact.shape == disc.one_loop.shape == (4,)
