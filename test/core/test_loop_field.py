"""Acceptance tests of the circular-loop field (issue 2, physics item 1).

References: the on-axis closed form, magpylib's Circle (Ortner et al. 2023, written by no one here), the dipole
far field, and the polyline Biot-Savart sum of msbs_core.physics.biot_savart with a convergence check.
Errors are relative to |B| at each point: max_p |B - B_ref| / |B_ref|.
"""
from __future__ import annotations

import numpy as np
import pytest
from msbs_core.physics.biot_savart import loop_field_polyline
from msbs_core.physics.loop_field import loop_field, loop_field_local
from msbs_core.units import MU0
from msbs_testing.loop_reference import (
    dipole_field,
    magpy_local_field,
    magpy_loop_field,
    points_around_loop,
    textbook_field_50_digits,
    unit,
)
from numpy.testing import assert_allclose

RADIUS = 0.08  # the rig's electromagnet (mean diameter 160 mm)
TURNS_CURRENT = 255 * 20.0  # 255 turns at 20 A
CENTER = np.array([0.095, -0.095, -0.1435])
AXIS = unit([0.3, -0.5, 0.8])
N_POINTS = 2000


def rel_err(b: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return np.linalg.norm(b - ref, axis=-1) / np.linalg.norm(ref, axis=-1)


def on_axis(z: np.ndarray, a: float, current: float) -> np.ndarray:
    return MU0 * current * a**2 / (2.0 * (a**2 + z**2) ** 1.5)


def test_on_axis_closed_form_exactly_on_axis():
    """r = 0 exactly: B_z = mu0 I a^2 / (2 (a^2 + z^2)^1.5), B_x = B_y = 0, from the centre to 1000 radii."""
    a = RADIUS
    z = np.concatenate([[0.0], a * np.geomspace(1e-9, 1e3, 400), -a * np.geomspace(1e-9, 1e3, 400)])
    # loop at an offset centre on a coordinate axis, so that points on its axis are exactly representable
    c = np.array([0.0, 0.0, -0.25])
    pts = np.zeros((z.size, 3))
    pts[:, 2] = c[2] + z
    zz = pts[:, 2] - c[2]  # the offset actually represented
    b = loop_field(pts, [c], [[0.0, 0.0, 1.0]], [a], [TURNS_CURRENT])
    ref = on_axis(zz, a, TURNS_CURRENT)
    assert np.all(np.isfinite(b))
    assert_allclose(b[:, 2], ref, rtol=1e-13, atol=0)
    assert_allclose(b[:, :2], 0.0, rtol=0, atol=1e-15 * ref.min())
    # and along x and y axes (other orientation, other code path for the in-plane basis)
    for k in (0, 1):
        n = np.eye(3)[k]
        bk = loop_field(np.outer(zz, n), [[0.0, 0.0, 0.0]], [n], [a], [TURNS_CURRENT])
        assert_allclose(bk[:, k], ref, rtol=1e-13, atol=0)
        assert_allclose(np.delete(bk, k, axis=1), 0.0, rtol=0, atol=1e-15 * ref.min())


def test_on_axis_tilted_loop():
    """Points on the axis of a tilted, offset loop (rho is then rounding-small, not 0): still the closed form."""
    z = RADIUS * np.concatenate([[0.0], np.geomspace(1e-6, 100, 200), -np.geomspace(1e-6, 100, 200)])
    pts = CENTER + z[:, None] * AXIS
    b = loop_field(pts, [CENTER], [AXIS], [RADIUS], [TURNS_CURRENT])
    ref = on_axis(z, RADIUS, TURNS_CURRENT)[:, None] * AXIS
    assert rel_err(b, ref).max() < 1e-12


def test_single_point_doctest_value_and_units():
    """255 turns x 10 A, 20 mm above an 80 mm loop (Fig. 7's sensor point): about 18.3 mT, in tesla."""
    b = loop_field([[0.0, 0.0, 0.02]], [[0.0, 0.0, 0.0]], [[0.0, 0.0, 1.0]], [0.08], [2550.0])
    assert b.shape == (1, 3)
    assert_allclose(b[0, 2], MU0 * 2550 * 0.08**2 / (2 * (0.08**2 + 0.02**2) ** 1.5), rtol=1e-14)
    assert 0.0182 < b[0, 2] < 0.0184


# regions of (rho / a, z / a) over which the field must match magpylib to 1e-10
def _regions(rng: np.random.Generator) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    n = N_POINTS
    th = rng.uniform(0.0, np.pi, n)
    wire_d = 10 ** rng.uniform(-5, -1, n)  # distance to the wire / a (the tilted-frame rounding allows 1e-5)
    wire_t = rng.uniform(0.0, 2 * np.pi, n)
    return {
        'general': (rng.uniform(0.0, 3.0, n), rng.uniform(-3.0, 3.0, n)),
        'near_axis': (10 ** rng.uniform(-12, -1, n), rng.uniform(-3.0, 3.0, n)),
        'near_centre': (10 ** rng.uniform(-9, -1, n), rng.choice([-1, 1], n) * 10 ** rng.uniform(-9, -1, n)),
        'far_100x': (100 * np.sin(th), 100 * np.cos(th)),
        'far_1000x': (1000 * np.sin(th), 1000 * np.cos(th)),
        'far_1e5x': (1e5 * np.sin(th), 1e5 * np.cos(th)),
        'near_wire': (1.0 + wire_d * np.cos(wire_t), wire_d * np.sin(wire_t)),
        'loop_plane': (rng.uniform(0.0, 3.0, n), np.zeros(n)),
        # B_z -> 0 there (cos^2 theta = 1/3): the one physical cancellation left in the formulas
        'magic_angle': (np.sqrt(2 / 3) * (far := 10 ** rng.uniform(0.3, 3, n)), far / np.sqrt(3)),
    }


@pytest.mark.parametrize('region', ['general', 'near_axis', 'near_centre', 'far_100x', 'far_1000x', 'far_1e5x',
                                    'near_wire', 'loop_plane', 'magic_angle'])
def test_matches_magpylib_tilted_loop(region):
    """Random points around a tilted, offset loop, rig frame: |B - B_magpylib| / |B| < 1e-10, never NaN."""
    rng = np.random.default_rng([ord(c) for c in region])
    rho, z = _regions(rng)[region]
    pts = points_around_loop(rho * RADIUS, z * RADIUS, CENTER, AXIS, rng)
    b = loop_field(pts, [CENTER], [AXIS], [RADIUS], [TURNS_CURRENT])
    ref = magpy_loop_field(pts, CENTER, AXIS, RADIUS, TURNS_CURRENT)
    assert np.all(np.isfinite(b)), f'{region}: non-finite field at {pts[~np.isfinite(b).all(axis=1)][:3]}'
    err = rel_err(b, ref)
    worst = int(np.argmax(err))
    assert err.max() < 1e-10, (f'{region}: rel. error {err.max():.3e} at rho/a={rho[worst]!r}, z/a={z[worst]!r}, '
                               f'point {pts[worst].tolist()}, B={b[worst].tolist()}, ref={ref[worst].tolist()}')


def test_matches_magpylib_close_to_wire_local_frame():
    """1e-5 .. 1e-2 radii from the wire, loop frame: magpylib's own accuracy there is ~3e-16 a / d (measured
    against the 50-digit reference), so 1e-5 a is as close as it can referee 1e-10."""
    rng = np.random.default_rng(7)
    a = RADIUS
    d = a * 10 ** rng.uniform(-5, -2, 4000)
    t = rng.uniform(0, 2 * np.pi, d.size)
    rho, z = a + d * np.cos(t), d * np.sin(t)
    br, bz = loop_field_local(rho, z, a, TURNS_CURRENT)
    rbr, rbz = magpy_local_field(rho, z, a, TURNS_CURRENT)
    assert np.all(np.isfinite(br)) and np.all(np.isfinite(bz))
    err = np.hypot(br - rbr, bz - rbz) / np.hypot(rbr, rbz)
    worst = int(np.argmax(err))
    assert err.max() < 1e-10, f'rel. error {err.max():.3e} at rho={rho[worst]!r}, z={z[worst]!r}'


@pytest.mark.parametrize('region', ['very_near_wire', 'near_axis', 'near_centre', 'far', 'general'])
def test_matches_50_digit_textbook_formula(region):
    """Against the textbook formula in 50-digit arithmetic: down to 1e-10 radii from the wire (where magpylib
    itself loses 6 digits), 1e-12 radii from the axis and 1e5 radii away; never NaN.  1e-11 is 10x stricter than
    the issue; the worst measured is 2.7e-12, just above the branch switch m = 0.05 (textbook K/E branch)."""
    rng = np.random.default_rng([ord(c) for c in region])
    a, n = RADIUS, 150
    if region == 'very_near_wire':
        d, t = 10 ** rng.uniform(-10, -2, n), rng.uniform(0, 2 * np.pi, n)
        rho, z = 1.0 + d * np.cos(t), d * np.sin(t)
    elif region == 'near_axis':
        rho, z = 10 ** rng.uniform(-12, -1, n), rng.uniform(-3, 3, n)
    elif region == 'near_centre':
        rho, z = 10 ** rng.uniform(-9, -1, n), rng.choice([-1, 1], n) * 10 ** rng.uniform(-9, -1, n)
    elif region == 'far':
        r, th = 10 ** rng.uniform(1, 5, n), rng.uniform(0, np.pi, n)
        rho, z = r * np.sin(th), r * np.cos(th)
    else:
        rho, z = rng.uniform(0, 3, n), rng.uniform(-3, 3, n)
    rho, z = rho * a, z * a
    br, bz = loop_field_local(rho, z, a, TURNS_CURRENT)
    ref = np.array([textbook_field_50_digits(r, zz, a, TURNS_CURRENT) for r, zz in zip(rho, z, strict=True)])
    assert np.all(np.isfinite(br)) and np.all(np.isfinite(bz))
    err = np.hypot(br - ref[:, 0], bz - ref[:, 1]) / np.hypot(ref[:, 0], ref[:, 1])
    worst = int(np.argmax(err))
    assert err.max() < 1e-11, (f'{region}: rel. error {err.max():.3e} at rho={rho[worst]!r}, z={z[worst]!r}, '
                               f'a={a}: ({br[worst]!r}, {bz[worst]!r}) vs {tuple(ref[worst])}')


def test_finite_at_the_limits():
    """Never NaN: on the axis, at the centre, on the loop plane just off the wire, 1e7 radii away."""
    a = RADIUS
    rho = np.array([0.0, 0.0, a * (1 - 1e-12), a * (1 + 1e-12), a, a, 1e7 * a, 0.0, 1e-300])
    z = np.array([0.0, 1e7 * a, 0.0, 0.0, 1e-12 * a, -1e-12 * a, 0.0, -1e-300, 0.0])
    br, bz = loop_field_local(rho, z, a, TURNS_CURRENT)
    assert np.all(np.isfinite(br)) and np.all(np.isfinite(bz)), f'B_rho={br}, B_z={bz}'
    assert_allclose(bz[0], MU0 * TURNS_CURRENT / (2 * a), rtol=1e-15)


def test_local_frame_matches_magpylib_everywhere():
    """loop_field_local on a (rho, z) grid from 1e-12 to 1e4 radii in both directions."""
    a = RADIUS
    s = np.concatenate([[0.0], np.geomspace(1e-12, 1e4, 120)])
    rho, zp = np.meshgrid(s * a, s * a)
    rho, z = rho.ravel(), np.concatenate([zp.ravel()[: zp.size // 2], -zp.ravel()[zp.size // 2:]])
    keep = np.hypot(rho - a, z) > 1e-6 * a  # the grid contains rho = a, z = 0: the wire itself
    rho, z = rho[keep], z[keep]
    br, bz = loop_field_local(rho, z, a, -TURNS_CURRENT)
    rbr, rbz = magpy_local_field(rho, z, a, -TURNS_CURRENT)
    assert np.all(np.isfinite(br)) and np.all(np.isfinite(bz))
    err = np.hypot(br - rbr, bz - rbz) / np.hypot(rbr, rbz)
    worst = int(np.argmax(err))
    assert err.max() < 1e-10, f'rel. error {err.max():.3e} at rho/a={rho[worst] / a!r}, z/a={z[worst] / a!r}'


def test_dipole_far_field_limit():
    """Far away a loop is a dipole m = I pi a^2 n; the relative deviation is O((a / r)^2) and shrinks 100x/decade."""
    rng = np.random.default_rng(3)
    m = TURNS_CURRENT * np.pi * RADIUS**2 * AXIS
    worst = []
    for f in (30.0, 300.0, 3000.0):
        pts = CENTER + f * RADIUS * unit(rng.normal(size=(500, 3)))
        b = loop_field(pts, [CENTER], [AXIS], [RADIUS], [TURNS_CURRENT])
        err = rel_err(b, dipole_field(pts, CENTER, m))
        assert err.max() < 4.0 / f**2, f'{f} radii: {err.max():.3e}'
        worst.append(err.max())
    assert worst[1] < worst[0] / 50 and worst[2] < worst[1] / 50


def test_matches_polyline_biot_savart_with_convergence():
    """Inscribed M-gon (exact straight segments) -> the circle as O(1/M^2); Richardson to 1e-10."""
    rng = np.random.default_rng(11)
    rho = rng.uniform(0.0, 2.5, 300)
    z = rng.uniform(-2.0, 2.0, 300)
    keep = np.hypot(rho - 1.0, z) > 0.3
    pts = points_around_loop(rho[keep] * RADIUS, z[keep] * RADIUS, CENTER, AXIS, rng)
    b = loop_field(pts, [CENTER], [AXIS], [RADIUS], [TURNS_CURRENT])
    polys = {m: loop_field_polyline(pts, [CENTER], [AXIS], [RADIUS], [TURNS_CURRENT], n_segments=m)
             for m in (256, 512, 1024)}
    errs = {m: rel_err(p, b).max() for m, p in polys.items()}
    assert errs[1024] < 1e-4
    for lo, hi in ((256, 512), (512, 1024)):
        assert 3.8 < errs[lo] / errs[hi] < 4.2, f'not second order: {errs}'
    r1 = {m: (4 * polys[2 * m] - polys[m]) / 3 for m in (256, 512)}  # O(1/M^4)
    r2 = (16 * r1[512] - r1[256]) / 15  # O(1/M^6)
    assert rel_err(r2, b).max() < 1e-10, f'Richardson: {rel_err(r2, b).max():.3e}'
    # the midpoint rule converges to the same field
    mid = loop_field_polyline(pts, [CENTER], [AXIS], [RADIUS], [TURNS_CURRENT], n_segments=1024, method='midpoint')
    assert rel_err(mid, b).max() < 2e-4


def test_many_loops_sum_and_per_loop_shapes():
    """(P, 3) summed and (L, P, 3) per loop; the sum is the sum, and each loop matches magpylib."""
    rng = np.random.default_rng(5)
    centers = rng.uniform(-0.2, 0.2, (10, 3))
    axes = unit(rng.normal(size=(10, 3)))
    radii = rng.uniform(0.0175, 0.08, 10)
    currents = rng.uniform(-5e4, 5e4, 10)
    pts = rng.uniform(-0.3, 0.3, (50, 3))
    each = loop_field(pts, centers, axes, radii, currents, sum_loops=False)
    total = loop_field(pts, centers, axes, radii, currents)
    assert each.shape == (10, 50, 3) and total.shape == (50, 3)
    assert_allclose(each.sum(axis=0), total, rtol=1e-14, atol=1e-14 * np.abs(total).max())
    for j in range(10):
        assert rel_err(each[j], magpy_loop_field(pts, centers[j], axes[j], radii[j], currents[j])).max() < 1e-10


def test_linear_in_current_and_polarity():
    """B is odd in the current and flips with the axis (the right-hand rule, not a sign convention bug)."""
    rng = np.random.default_rng(9)
    pts = rng.uniform(-0.2, 0.2, (40, 3))
    b = loop_field(pts, [CENTER], [AXIS], [RADIUS], [TURNS_CURRENT])
    assert_allclose(loop_field(pts, [CENTER], [AXIS], [RADIUS], [-TURNS_CURRENT]), -b, rtol=1e-15, atol=0)
    assert_allclose(loop_field(pts, [CENTER], [-AXIS], [RADIUS], [TURNS_CURRENT]), -b, rtol=1e-13,
                    atol=1e-13 * np.abs(b).max())
    # right-hand rule: at the centre, B is along +axis for positive current
    b0 = loop_field(CENTER[None], [CENTER], [AXIS], [RADIUS], [TURNS_CURRENT])[0]
    assert_allclose(b0, MU0 * TURNS_CURRENT / (2 * RADIUS) * AXIS, rtol=1e-14)
