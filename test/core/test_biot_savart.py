"""The polyline Biot-Savart cross-check itself (msbs_core.physics.biot_savart) against textbook closed forms."""
from __future__ import annotations

import numpy as np
import pytest
from msbs_core.errors import InputError
from msbs_core.physics.biot_savart import (
    loop_polyline,
    perpendicular_basis,
    polyline_wrench,
    segment_field,
)
from msbs_core.units import MU0
from numpy.testing import assert_allclose


def test_finite_segment_closed_form_and_infinite_wire_limit():
    """A segment along z from -L to L, point at distance d in the mid-plane: B = mu0 I L / (2 pi d sqrt(L^2+d^2))
    along +y for a point on +x (right-hand rule); as L -> inf, mu0 I / (2 pi d)."""
    i, d = 7.0, 0.01
    for half in (0.01, 1.0, 1e3):
        b = segment_field([[d, 0.0, 0.0]], [[0.0, 0.0, -half]], [[0.0, 0.0, half]], [i])[0]
        assert_allclose(b, [0.0, MU0 * i * half / (2 * np.pi * d * np.hypot(half, d)), 0.0], rtol=1e-14, atol=0)
    assert_allclose(b[1], MU0 * i / (2 * np.pi * d), rtol=1e-9)


def test_midpoint_rule_converges_to_exact_segment():
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.2, 0.2, (50, 3)) + [0.0, 0.0, 0.5]
    a, b = np.array([[0.0, 0.0, 0.0]]), np.array([[0.1, 0.05, 0.02]])
    exact = segment_field(pts, a, b, 3.0)
    t = np.linspace(0.0, 1.0, 201)[:, None]
    starts, ends = a + t[:-1] * (b - a), a + t[1:] * (b - a)
    mid = segment_field(pts, starts, ends, 3.0, method='midpoint')
    assert_allclose(mid, exact, rtol=1e-4, atol=1e-4 * np.abs(exact).max())
    assert_allclose(segment_field(pts, starts, ends, 3.0), exact, rtol=1e-12, atol=1e-13 * np.abs(exact).max())


def test_polygon_orientation_and_closure():
    n = np.array([0.2, -0.3, 0.9])
    u, v = perpendicular_basis(n)
    assert_allclose(np.cross(u, v), n / np.linalg.norm(n), rtol=0, atol=1e-15)
    verts = loop_polyline([0.1, 0.2, 0.3], n, 0.05, 64)
    assert verts.shape == (65, 3)
    assert np.array_equal(verts[0], verts[-1])
    assert_allclose(np.linalg.norm(verts - [0.1, 0.2, 0.3], axis=1), 0.05, rtol=1e-14)
    # vector area 1/2 sum r x dr is along +n (right-handed circulation), magnitude of the inscribed 64-gon
    area = 0.5 * np.cross(verts[:-1] - [0.1, 0.2, 0.3], verts[1:] - verts[:-1]).sum(axis=0)
    assert_allclose(area, 0.5 * 64 * 0.05**2 * np.sin(2 * np.pi / 64) * n / np.linalg.norm(n), rtol=1e-13)


def test_polyline_wrench_in_a_uniform_field():
    """Uniform B: no net force on a closed polygon, torque = I A_polygon n x B about any point."""

    class Loops:
        centers = np.array([[0.01, 0.02, 0.03]])
        axes = np.array([[0.0, 0.6, 0.8]])
        radii = np.array([0.02])
        currents = np.array([5.0])

    b0 = np.array([0.1, -0.2, 0.05])
    m = 64
    f, t = polyline_wrench(Loops, Loops, [0.3, -0.1, 0.0], n_segments=m, field=lambda p: np.tile(b0, (len(p), 1)))
    area = 0.5 * m * 0.02**2 * np.sin(2 * np.pi / m)
    assert_allclose(f, 0.0, atol=1e-17)
    assert_allclose(t, 5.0 * area * np.cross(Loops.axes[0], b0), rtol=1e-13)


@pytest.mark.parametrize(('call', 'word'), [
    (lambda: loop_polyline([0, 0, 0], [0, 0, 0], 0.1, 8), 'axis'),
    (lambda: loop_polyline([0, 0, 0], [0, 0, 1], -0.1, 8), 'radius'),
    (lambda: loop_polyline([0, 0, 0], [0, 0, 1], 0.1, 2), 'n_segments'),
    (lambda: segment_field([[1, 0, 0]], [[0, 0, 0]], [[0, 0, 1]], 1.0, method='simpson'), 'method'),
])
def test_bad_input_is_named(call, word):
    with pytest.raises(InputError, match=word):
        call()
