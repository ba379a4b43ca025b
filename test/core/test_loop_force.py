"""Acceptance tests of the loop force and moment (issue 2, physics item 3: Eq. 9).

References: Newton's third law (swap target and source, moments about one common point), the coaxial closed
form F = I1 I2 dM/dd with Maxwell's mutual inductance, the dipole far-field force grad(m . B) and torque m x B,
magpylib's getFT (independent meshing, Richardson-extrapolated) and the polyline sum of biot_savart.
"""
from __future__ import annotations

import magpylib
import numpy as np
import pytest
from msbs_core.physics.biot_savart import polyline_wrench
from msbs_core.physics.loop_field import loop_field
from msbs_core.physics.loop_force import LoopSet, loop_wrench, quadrature_order
from msbs_core.units import MU0
from msbs_testing.loop_reference import (
    MU0_FIX,
    dipole_dipole_force,
    dipole_field,
    magpy_circles,
    unit,
)
from numpy.testing import assert_allclose
from scipy.special import ellipe, ellipk


def loops(centers, axes, radii, currents) -> LoopSet:
    return LoopSet(centers=np.asarray(centers, float), axes=unit(np.asarray(axes, float)),
                   radii=np.asarray(radii, float), currents=np.asarray(currents, float))


def random_pair(rng: np.random.Generator, n_target: int, n_source: int, min_gap: float) -> tuple[LoopSet, LoopSet]:
    """Random tilted target and source loops whose wires stay at least ``min_gap`` m apart (by sampling)."""
    while True:
        t = loops(rng.uniform(-0.05, 0.05, (n_target, 3)), rng.normal(size=(n_target, 3)),
                  rng.uniform(0.01, 0.03, n_target), rng.uniform(1e3, 5e4, n_target) * rng.choice([-1, 1], n_target))
        s = loops(rng.uniform(-0.15, 0.15, (n_source, 3)), rng.normal(size=(n_source, 3)),
                  rng.uniform(0.02, 0.08, n_source), rng.uniform(1e3, 3e4, n_source) * rng.choice([-1, 1], n_source))
        if _wire_gap(t, s) > min_gap:
            return t, s


def _wire_gap(a: LoopSet, b: LoopSet, n: int = 720) -> float:
    """Smallest distance between the wires of a and b: a's wire sampled, b's distance exact (torus distance)."""
    phi = 2 * np.pi * np.arange(n) / n
    pts = []
    for c, ax, r in zip(a.centers, a.axes, a.radii, strict=True):
        u = np.cross(ax, np.eye(3)[np.argmin(np.abs(ax))])
        u /= np.linalg.norm(u)
        v = np.cross(ax, u)
        pts.append(c + r * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v))
    pts = np.concatenate(pts)
    d = pts[None, :, :] - b.centers[:, None, :]
    z = np.einsum('lpk,lk->lp', d, b.axes)
    rho = np.sqrt(np.maximum(np.einsum('lpk,lpk->lp', d, d) - z * z, 0.0))
    return float(np.sqrt((rho - b.radii[:, None]) ** 2 + z * z).min())


# --------------------------------------------------------------------------------------- Newton's third law
@pytest.mark.parametrize('seed', range(8))
def test_newtons_third_law(seed):
    """F(t <- s) = -F(s <- t) and M_O(t <- s) = -M_O(s <- t) about one point O, to 1e-12 relative."""
    rng = np.random.default_rng(seed)
    target, source = random_pair(rng, 1 + seed % 3, 1 + (seed + 1) % 4, min_gap=0.004)
    o = rng.uniform(-0.1, 0.1, 3)
    f_ts, m_ts = loop_wrench(target, source, o)
    f_st, m_st = loop_wrench(source, target, o)
    scale_f = max(np.linalg.norm(f_ts), np.linalg.norm(f_st))
    scale_m = max(np.linalg.norm(m_ts), np.linalg.norm(m_st))
    assert np.linalg.norm(f_ts + f_st) <= 1e-12 * scale_f, f'seed {seed}: F {f_ts} vs {f_st}'
    assert np.linalg.norm(m_ts + m_st) <= 1e-12 * scale_m, f'seed {seed}: M {m_ts} vs {m_st}'


def test_newtons_third_law_model_magnet_near_coil():
    """A 17.5 mm model-magnet loop 5 mm from an 80 mm, 255-turn coil's wire (the hardest rig-like case)."""
    coil = loops([[0.0, 0.0, 0.0]], [[0.0, 0.0, 1.0]], [0.08], [255 * 20.0])
    magnet = loops([[0.08 + 0.0175 + 0.005, 0.0, 0.01]], [[0.2, 0.0, 1.0]], [0.0175], [4.4245e4])
    o = np.array([0.0, 0.0, -0.04])
    f1, m1 = loop_wrench(magnet, coil, o)
    f2, m2 = loop_wrench(coil, magnet, o)
    assert np.linalg.norm(f1 + f2) <= 1e-12 * np.linalg.norm(f1)
    assert np.linalg.norm(m1 + m2) <= 1e-12 * np.linalg.norm(m1)


def test_moment_transport_and_linearity():
    """M about O' = M about O + (O - O') x F; the wrench is bilinear in the currents."""
    rng = np.random.default_rng(21)
    target, source = random_pair(rng, 2, 3, min_gap=0.01)
    o1, o2 = rng.uniform(-0.1, 0.1, (2, 3))
    f1, m1 = loop_wrench(target, source, o1)
    f2, m2 = loop_wrench(target, source, o2)
    assert_allclose(f2, f1, rtol=1e-13, atol=1e-13 * np.linalg.norm(f1))
    assert_allclose(m2, m1 + np.cross(o1 - o2, f1), rtol=0, atol=1e-12 * np.linalg.norm(m1))
    f3, _ = loop_wrench(target.with_currents(-2.5 * target.currents), source, o1)
    assert_allclose(f3, -2.5 * f1, rtol=1e-13, atol=1e-13 * np.linalg.norm(f1))


def test_default_quadrature_is_converged():
    """The automatic n_quad agrees with 3x as many nodes to 1e-12 (trapezoid on a periodic analytic integrand)."""
    rng = np.random.default_rng(4)
    for min_gap in (0.002, 0.01, 0.05):
        target, source = random_pair(rng, 2, 3, min_gap=min_gap)
        o = np.zeros(3)
        f, m = loop_wrench(target, source, o)
        n = quadrature_order(target, source)
        f3, m3 = loop_wrench(target, source, o, n_quad=3 * n)
        assert np.linalg.norm(f - f3) <= 1e-12 * np.linalg.norm(f3), f'gap {min_gap}: n={n}'
        assert np.linalg.norm(m - m3) <= 1e-12 * np.linalg.norm(m3), f'gap {min_gap}: n={n}'


# --------------------------------------------------------------------------------------- coaxial closed form
def mutual_inductance(a: float, b: float, d: float) -> float:
    """Maxwell: M = mu0 sqrt(ab) ((2/k - k) K(k) - (2/k) E(k)), k^2 = 4ab / ((a+b)^2 + d^2)."""
    k2 = 4 * a * b / ((a + b) ** 2 + d**2)
    k = np.sqrt(k2)
    return MU0 * np.sqrt(a * b) * ((2 / k - k) * ellipk(k2) - 2 / k * ellipe(k2))


def mutual_inductance_dd(a: float, b: float, d: float) -> float:
    """dM/dd, analytically: dM/dk = mu0 sqrt(ab) [(2 - k^2) E / (k^2 (1 - k^2)) - 2 K / k^2],
    dk/dd = -k d / ((a + b)^2 + d^2)  (with dK/dk = E/(k k'^2) - K/k, dE/dk = (E - K)/k)."""
    s = (a + b) ** 2 + d**2
    k2 = 4 * a * b / s
    k = np.sqrt(k2)
    kk, ee = ellipk(k2), ellipe(k2)
    dm_dk = MU0 * np.sqrt(a * b) * ((2 - k2) * ee / (k2 * (1 - k2)) - 2 * kk / k2)
    return dm_dk * (-k * d / s)


COAXIAL_CASES = [  # source radius a, target radius b, separation d (m)
    (0.08, 0.08, 0.10),
    (0.05, 0.0175, 0.04),
    (0.0175, 0.05, 0.20),
    (0.08, 0.05, 0.01),
    (0.10, 0.10, 0.002),
    (0.05, 0.05, 1.0),
    (0.05, 0.0175, -0.09),
]


def test_reference_derivative_of_maxwell_inductance():
    """The analytic dM/dd above agrees with a 6th-order central difference of M (checks the reference itself)."""
    for a, b, d in COAXIAL_CASES:
        h = 0.01 * abs(d)  # M varies on the scale |d| when the loops nearly touch
        c = np.array([-1, 9, -45, 0, 45, -9, 1]) / 60.0
        fd = sum(ci * mutual_inductance(a, b, d + (j - 3) * h) for j, ci in enumerate(c)) / h
        assert_allclose(mutual_inductance_dd(a, b, d), fd, rtol=1e-8)


@pytest.mark.parametrize(('a', 'b', 'd'), COAXIAL_CASES)
def test_coaxial_force_equals_gradient_of_mutual_inductance(a, b, d):
    """Coaxial loops on a tilted common axis: F = I1 I2 dM/dd along the axis, to 1e-9 relative; no side force."""
    axis = unit([0.3, -0.4, 0.866])
    c_src = np.array([0.01, -0.02, 0.03])
    i1, i2 = 255 * 20.0, -4.4245e4
    source = loops([c_src], [axis], [a], [i1])
    target = loops([c_src + d * axis], [axis], [b], [i2])
    f, m = loop_wrench(target, source, c_src)
    expected = i1 * i2 * mutual_inductance_dd(a, b, d)
    assert_allclose(f @ axis, expected, rtol=1e-9)
    assert np.linalg.norm(f - (f @ axis) * axis) <= 1e-12 * abs(expected)
    assert np.linalg.norm(m) <= 1e-12 * abs(expected) * (a + b)  # about a point on the common axis


# --------------------------------------------------------------------------------------- dipole limits
@pytest.mark.parametrize('seed', range(3))
def test_dipole_far_field_force(seed):
    """Two small loops far apart: F -> grad(m2 . B1) of two point dipoles, with an O((a/r)^2) correction."""
    rng = np.random.default_rng(100 + seed)
    errs = []
    for ratio in (1e-1, 1e-2, 1e-3):
        r = 0.2
        a1, a2 = ratio * r, 0.6 * ratio * r
        n1, n2 = unit(rng.normal(size=3)), unit(rng.normal(size=3))
        c1 = rng.uniform(-0.05, 0.05, 3)
        c2 = c1 + r * unit(rng.normal(size=3))
        i1, i2 = 3e3, -7e3
        f, m = loop_wrench(loops([c2], [n2], [a2], [i2]), loops([c1], [n1], [a1], [i1]), c2)
        m1, m2 = i1 * np.pi * a1**2 * n1, i2 * np.pi * a2**2 * n2
        ref = dipole_dipole_force(m1, m2, c2 - c1)
        err = np.linalg.norm(f - ref) / np.linalg.norm(ref)
        assert err < 20 * ratio**2, f'a/r={ratio}: {err:.3e}'
        errs.append(err)
        torque_ref = np.cross(m2, dipole_field(c2[None], c1, m1)[0])
        assert np.linalg.norm(m - torque_ref) < 20 * ratio**2 * np.linalg.norm(torque_ref)
    assert errs[2] < errs[1] / 30 < errs[0] / 900  # second order: ~100x per decade


def test_torque_on_tilted_small_loop_is_m_cross_b():
    """A small tilted loop in a coil's field: torque about its centre -> m x B(centre), error O((a/L)^2)."""
    coil = loops([[0.0, 0.0, -0.1]], [[0.1, 0.2, 1.0]], [0.08], [255 * 20.0])
    c = np.array([0.03, -0.02, 0.0])
    n = unit([1.0, -0.5, 0.3])
    b = loop_field(c[None], coil.centers, coil.axes, coil.radii, coil.currents)[0]
    errs = []
    for a in (1e-2, 1e-3, 1e-4):
        cur = 1e3
        _, m = loop_wrench(loops([c], [n], [a], [cur]), coil, c)
        ref = np.cross(cur * np.pi * a**2 * n, b)
        errs.append(np.linalg.norm(m - ref) / np.linalg.norm(ref))
    assert errs[0] < 1e-3 and errs[2] < 1e-7  # measured 6.7e-4 and 6.6e-8
    assert errs[1] < errs[0] / 50 and errs[2] < errs[1] / 50


# --------------------------------------------------------------------------------------- magpylib getFT
def magpy_wrench(target: LoopSet, source: LoopSet, o: np.ndarray, meshing: int) -> tuple[np.ndarray, np.ndarray]:
    """magpylib.getFT (meshing segments per target loop; the targets as one Collection), paper mu0."""
    srcs = magpy_circles(source.centers, source.axes, source.radii, source.currents)
    tgt = magpylib.Collection(magpy_circles(target.centers, target.axes, target.radii, target.currents))
    f, m = magpylib.getFT(srcs, tgt, pivot=o, meshing=meshing, squeeze=False)
    f, m = np.asarray(f).reshape(len(srcs), 3), np.asarray(m).reshape(len(srcs), 3)
    return f.sum(axis=0) * MU0_FIX, m.sum(axis=0) * MU0_FIX


@pytest.mark.parametrize('seed', range(3))
def test_matches_magpylib_getft(seed):
    """magpylib's getFT converges as 1/n^2 (equal-area polygon, midpoints); Richardson on n = 1024, 2048
    referees 1e-11."""
    rng = np.random.default_rng(200 + seed)
    target, source = random_pair(rng, 2, 3, min_gap=0.01)
    o = rng.uniform(-0.05, 0.05, 3)
    f, m = loop_wrench(target, source, o)
    f1, m1 = magpy_wrench(target, source, o, 1024)
    f2, m2 = magpy_wrench(target, source, o, 2048)
    e1 = np.linalg.norm(f1 - f) / np.linalg.norm(f)
    e2 = np.linalg.norm(f2 - f) / np.linalg.norm(f)
    assert e1 < 1e-5 and 3.5 < e1 / e2 < 4.5, f'magpylib not converging to ours: {e1:.3e}, {e2:.3e}'
    fr, mr = (4 * f2 - f1) / 3, (4 * m2 - m1) / 3
    assert np.linalg.norm(fr - f) <= 1e-11 * np.linalg.norm(f), f'{f} vs magpylib {fr}'
    assert np.linalg.norm(mr - m) <= 1e-11 * np.linalg.norm(m), f'{m} vs magpylib {mr}'


# --------------------------------------------------------------------------------------- polyline
def test_matches_polyline_wrench():
    """The polyline sum over target segments converges to the loop wrench as O(1/M^2), both with the analytic
    source field (quadrature alone) and with polyline sources (no elliptic integrals at all)."""
    rng = np.random.default_rng(31)
    target, source = random_pair(rng, 2, 2, min_gap=0.01)
    o = rng.uniform(-0.05, 0.05, 3)
    f, m = loop_wrench(target, source, o)

    def field(p):
        return loop_field(p, source.centers, source.axes, source.radii, source.currents)

    ws = {n: polyline_wrench(target, source, o, n_segments=n, field=field) for n in (256, 512)}
    e = {n: np.linalg.norm(w[0] - f) / np.linalg.norm(f) for n, w in ws.items()}
    assert 3.8 < e[256] / e[512] < 4.2 and e[512] < 1e-4
    fr = (4 * ws[512][0] - ws[256][0]) / 3
    mr = (4 * ws[512][1] - ws[256][1]) / 3
    assert np.linalg.norm(fr - f) < 1e-8 * np.linalg.norm(f)
    assert np.linalg.norm(mr - m) < 1e-8 * np.linalg.norm(m)
    fp, mp = polyline_wrench(target, source, o, n_segments=512, source_segments=512)
    assert np.linalg.norm(fp - f) < 3e-4 * np.linalg.norm(f)
    assert np.linalg.norm(mp - m) < 3e-4 * np.linalg.norm(m)


# --------------------------------------------------------------------------------------- fast evaluator
def test_wrench_evaluator_matches_loop_wrench_at_any_pose():
    """WrenchEvaluator (the simulation's fast path) = loop_wrench on the moved body, moments about its origin."""
    from msbs_core.physics.loop_force import WrenchEvaluator
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(41)
    _, sources = random_pair(rng, 1, 10, min_gap=0.0)
    body = loops([[-0.03, 0.0, 0.0], [0.03, 0.0, 0.0]], [[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]], [0.0175, 0.0175],
                 [4.4245e4, 4.4245e4])
    sources = loops(sources.centers * 2.0, sources.axes, sources.radii, sources.currents)  # keep them clear
    checked = 0
    for k in range(5):
        rot = Rotation.from_rotvec(rng.normal(scale=0.3, size=3)).as_matrix()
        t = rng.uniform(-0.01, 0.01, 3) + [0.0, 0.0, -0.04]
        moved = body.transformed(rot, t)
        if _wire_gap(moved, sources) < 0.005:
            continue
        n = quadrature_order(moved, sources)
        w = WrenchEvaluator(body, sources, n).matrix(rot, t) @ sources.currents
        f, m = loop_wrench(moved, sources, t, n_quad=n)
        assert np.linalg.norm(w[:3] - f) <= 1e-12 * np.linalg.norm(f), f'pose {k}'
        assert np.linalg.norm(w[3:] - m) <= 1e-12 * np.linalg.norm(m), f'pose {k}'
        checked += 1
    assert checked >= 3
