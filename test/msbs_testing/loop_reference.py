"""Independent references for the loop physics tests: magpylib (test-only dependency) and textbook closed forms.

magpylib uses scipy's CODATA mu0 (1.25663706127e-6), which differs from the paper's 4 pi 1e-7 by 1.3e-10
relative; every magpylib field and force is rescaled to the paper's mu0 here, or a 1e-10 comparison would
measure the constant instead of the code.
"""
from __future__ import annotations

import magpylib
import numpy as np
from msbs_core.units import MU0
from scipy.spatial.transform import Rotation

#: multiply magpylib B (and forces/torques, which are linear in B) by this to get the paper's mu0
MU0_FIX = MU0 / magpylib.mu_0


def rotation_to(axis: np.ndarray) -> Rotation:
    """A rotation taking +z to ``axis`` (magpylib's Circle lies in its local xy plane, current right-handed +z)."""
    n = np.asarray(axis, float) / np.linalg.norm(axis)
    if np.allclose(n, [0.0, 0.0, 1.0], atol=0.0, rtol=0.0):
        return Rotation.identity()
    rot, _ = Rotation.align_vectors([n], [[0.0, 0.0, 1.0]])
    return rot


def magpy_circles(centers, axes, radii, currents) -> list:
    """magpylib Circle objects for a set of loops (currents in ampere-turns)."""
    return [magpylib.current.Circle(current=float(i), diameter=2.0 * float(a), position=np.asarray(c, float),
                                    orientation=rotation_to(n))
            for c, n, a, i in zip(np.atleast_2d(centers), np.atleast_2d(axes), np.atleast_1d(radii),
                                  np.atleast_1d(currents), strict=True)]


def magpy_loop_field(points, center, axis, radius, current) -> np.ndarray:
    """B (P, 3) in T of one loop by magpylib's functional interface, at the paper's mu0."""
    p = np.atleast_2d(np.asarray(points, float))
    n = p.shape[0]
    rot = rotation_to(axis)
    b = magpylib.func.circle_field('B', p, np.full(n, 2.0 * radius), np.full(n, float(current)),
                                   positions=np.tile(np.asarray(center, float), (n, 1)),
                                   orientations=Rotation.from_quat(np.tile(rot.as_quat(), (n, 1))), squeeze=False)
    return b * MU0_FIX


def magpy_local_field(rho, z, radius, current) -> tuple[np.ndarray, np.ndarray]:
    """(B_rho, B_z) of a loop in its own frame by magpylib's core kernel (no rotation, no rounding of it)."""
    rho = np.asarray(rho, float)
    n = rho.size
    h = magpylib.core.current_circle_Hfield(np.full(n, float(radius)), rho.ravel(), np.asarray(z, float).ravel(),
                                            np.full(n, float(current)))
    return MU0 * h[0].reshape(rho.shape), MU0 * h[2].reshape(rho.shape)


def dipole_field(points, center, moment) -> np.ndarray:
    """B (P, 3) of a point dipole ``moment`` (A m^2) at ``center``: mu0/(4 pi) (3 (m.r^) r^ - m) / r^3."""
    r = np.atleast_2d(points) - np.asarray(center, float)
    d = np.linalg.norm(r, axis=1, keepdims=True)
    rh = r / d
    m = np.asarray(moment, float)
    return MU0 / (4 * np.pi) * (3 * (rh @ m)[:, None] * rh - m) / d**3


def dipole_dipole_force(m1, m2, r) -> np.ndarray:
    """Force (3,) on dipole m2 from dipole m1, r = position of 2 minus position of 1 (grad(m2 . B1))."""
    d = np.linalg.norm(r)
    rh = np.asarray(r, float) / d
    m1, m2 = np.asarray(m1, float), np.asarray(m2, float)
    return 3 * MU0 / (4 * np.pi * d**4) * ((rh @ m1) * m2 + (rh @ m2) * m1 + (m1 @ m2) * rh
                                           - 5 * (rh @ m1) * (rh @ m2) * rh)


def points_around_loop(rho, z, center, axis, rng: np.random.Generator) -> np.ndarray:
    """Rig-frame points at cylindrical (rho, z) of a loop, random azimuth: (P, 3)."""
    n = np.asarray(axis, float) / np.linalg.norm(axis)
    helper = np.eye(3)[np.argmin(np.abs(n))]
    u = np.cross(n, helper)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    phi = rng.uniform(0.0, 2.0 * np.pi, np.size(rho))
    rho, z = np.asarray(rho, float), np.asarray(z, float)
    return (np.asarray(center, float) + rho[:, None] * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)
            + z[:, None] * n)


def unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def textbook_field_50_digits(rho: float, z: float, radius: float, current: float) -> tuple[float, float]:
    """(B_rho, B_z) of a loop by the textbook K/E formula (Smythe 7.10) in 50-digit decimal arithmetic.

    The inputs are taken as the exact binary values they are; K and E come from the arithmetic-geometric mean
    (K = pi / (2 AGM(1, kc)), E = K (1 - sum 2^(n-1) c_n^2)).  At 50 digits the formula's cancellations (on the
    axis, far away, at the wire) leave far more than 16 correct digits, so this is a reference no float code
    can match by sharing its rounding.  rho must be > 0.  Slow (~1 ms a point).
    """
    from decimal import Decimal, localcontext

    with localcontext() as ctx:
        ctx.prec = 50
        pi = Decimal('3.14159265358979323846264338327950288419716939937510582097494')
        rho_d, z_d, a, cur = (Decimal(float(x)) for x in (rho, z, radius, current))
        alpha2 = (a - rho_d) ** 2 + z_d * z_d
        beta2 = (a + rho_d) ** 2 + z_d * z_d
        m = 4 * a * rho_d / beta2
        x, y, c2sum, weight = Decimal(1), (alpha2 / beta2).sqrt(), m / 2, Decimal(1) / 2
        while True:
            c = (x - y) / 2
            x, y = (x + y) / 2, (x * y).sqrt()
            weight *= 2
            c2sum += weight * c * c
            if abs(c) < Decimal(10) ** -40:
                break
        k = pi / (2 * x)
        e = k * (1 - c2sum)
        beta = beta2.sqrt()
        c0 = Decimal(2) * Decimal(10) ** -7 * cur  # mu0 / (2 pi) = 2e-7 exactly
        s2 = rho_d * rho_d + z_d * z_d
        b_rho = c0 * z_d / (rho_d * beta) * (-k + (a * a + s2) / alpha2 * e)
        b_z = c0 / beta * (k + (a * a - s2) / alpha2 * e)
        return float(b_rho), float(b_z)
