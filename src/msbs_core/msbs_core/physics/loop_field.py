"""Magnetic flux density of circular filament loops (the paper's Eq. 10/11), closed form, vectorised.

A loop of radius a (m) carrying I ampere-turns, in its own cylindrical frame (rho from the axis, z along it,
current right-handed about +z): Smythe's elliptic-integral form (Static and Dynamic Electricity, 1950, sec. 7.10;
Jackson 3rd ed. sec. 5.5), rewritten without cancellation for m = 4 a rho / beta^2 < 0.05 (the axis and the far
field), mu0 = 4 pi 1e-7 exactly.  The rewrite and its accuracy: ``src/msbs_core/docs/loop_field.md``.  On the
wire itself the field is infinite (inf or nan).
"""
from __future__ import annotations

import numpy as np

#: mu0 / (2 pi), exact for mu0 = 4 pi 1e-7 (the paper's mu0/4pi = 1e-7)
MU0_OVER_2PI = 2e-7

#: below this elliptic parameter m = k^2 the cancellation-free form is used
_SMALL_M = 0.05
_N_SERIES = 14


def _j_series_coefficients(n_terms: int) -> np.ndarray:
    """Coefficients of J(m) = sum_n c_n m^n, highest power first (for Horner)."""
    c = [3.0 * np.pi / 16.0]
    for n in range(n_terms - 1):
        c.append(c[-1] * (n + 1.5) * (n + 0.5) / ((n + 3.0) * (n + 1.0)))
    return np.array(c[::-1])


#: the J series' coefficients, highest power first (the compiled coil model takes them too)
J_COEFFS = _j_series_coefficients(_N_SERIES)


def _horner(coeffs: np.ndarray, x: np.ndarray) -> np.ndarray:
    acc = np.full_like(x, coeffs[0])
    for c in coeffs[1:]:
        acc *= x
        acc += c
    return acc


def loop_field_components(rho: np.ndarray, z: np.ndarray, radius: np.ndarray | float,
                          current: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """Field of a loop in its own cylindrical frame, as (B_rho / rho, B_z).

    Args:
        rho: distance from the loop axis, m, any shape (>= 0).
        z: axial coordinate from the loop centre, m, same shape.
        radius: loop radius a, m (> 0), broadcastable.
        current: ampere-turns N*I, A, broadcastable; positive is right-handed about +z.

    Returns:
        (B_rho / rho in T/m, B_z in T), broadcast shape.  B_rho / rho is finite on the axis.
    """
    rho, z, a, cur = np.broadcast_arrays(np.asarray(rho, float), np.asarray(z, float),
                                         np.asarray(radius, float), np.asarray(current, float))
    shape = rho.shape
    br_rho, bz = components_flat(rho.ravel(), z.ravel(), a.ravel(), MU0_OVER_2PI * cur.ravel())
    return br_rho.reshape(shape), bz.reshape(shape)


def components_flat(rho, z, a, c0, small_m: float = _SMALL_M):
    """(B_rho / rho in T/m, B_z in T) for 1-D arrays rho, z, a (m); c0 = mu0 I / (2 pi) (T m).

    ``small_m`` is the branch threshold: 0.05 keeps every component within ~3e-12 of |B|; a caller that needs
    less (the wrench evaluator: forces to 1e-10) may lower it to 0.01 (1.2e-11 worst, far field) and so skip
    the masked two-branch path wherever no point is that close to an axis or that far away.
    """
    z2 = z * z
    alpha2 = (a - rho) ** 2 + z2
    beta2 = (a + rho) ** 2 + z2
    m = 4.0 * a * rho / beta2
    small = np.flatnonzero(m < small_m)
    if small.size == m.size:
        return _small_branch(rho, z, a, c0, alpha2, beta2, m)
    if small.size == 0:
        return _large_branch(rho, z, a, c0, alpha2, beta2, m)
    large = np.flatnonzero(m >= small_m)
    br_rho = np.empty_like(rho)
    bz = np.empty_like(rho)
    args = (rho, z, a, c0, alpha2, beta2, m)
    br_rho[small], bz[small] = _small_branch(*(x.take(small) for x in args))
    br_rho[large], bz[large] = _large_branch(*(x.take(large) for x in args))
    return br_rho, bz


def _small_branch(rho, z, a, c0, alpha2, beta2, m):
    j = _horner(J_COEFFS, m)
    from scipy.special import ellipe  # here, not at import: `msbs` starts without scipy.special

    e = ellipe(m)
    beta = np.sqrt(beta2)
    a2 = a * a
    common = c0 * 2.0 * a2 / (beta * alpha2)
    br_rho = common * 4.0 * z * j / beta2
    bz = common * (e - 4.0 * rho * rho * j / beta2)
    return br_rho, bz


def _large_branch(rho, z, a, c0, alpha2, beta2, m):
    kc2 = alpha2 / beta2
    from scipy.special import ellipe, ellipkm1

    k = ellipkm1(kc2)
    # within ~1e-8 radii of the wire m = 4 a rho / beta^2 can round to 1 + 2^-52, where scipy's ellipe is nan
    e = ellipe(np.minimum(m, 1.0))
    beta = np.sqrt(beta2)
    s2 = rho * rho + z * z
    a2 = a * a
    br_rho = c0 * z / (rho * rho * beta) * (-k + (a2 + s2) / alpha2 * e)
    # a^2 - rho^2 - z^2 as (a - rho)(a + rho) - z^2: a*a - (rho*rho + z*z) cancels near the wire (3e-7 at 2e-9 a)
    bz = c0 / beta * (k + ((a - rho) * (a + rho) - z * z) / alpha2 * e)
    return br_rho, bz


def loop_field_local(rho, z, radius, current) -> tuple[np.ndarray, np.ndarray]:
    """(B_rho, B_z) in tesla of a loop in its own cylindrical frame; see :func:`loop_field_components`."""
    br_rho, bz = loop_field_components(rho, z, radius, current)
    return br_rho * np.asarray(rho, float), bz


def loop_field(points, centers, axes, radii, currents, sum_loops: bool = True) -> np.ndarray:
    """Flux density of L circular loops at P points, rig frame.

    Args:
        points: (P, 3) field points, m.
        centers: (L, 3) loop centres, m.
        axes: (L, 3) unit normals; the current circulates right-handed about them.
        radii: (L,) radii, m (> 0).
        currents: (L,) ampere-turns N*I, A.
        sum_loops: sum over loops (default) or return each loop's field.

    Returns:
        B in tesla: (P, 3) if ``sum_loops`` else (L, P, 3).

    >>> import numpy as np
    >>> b = loop_field([[0, 0, 0.02]], [[0, 0, 0]], [[0, 0, 1]], [0.08], [255 * 10.0])
    >>> bool(np.isclose(b[0, 2], 4e-7 * np.pi * 2550 * 0.08**2 / (2 * (0.08**2 + 0.02**2) ** 1.5)))
    True
    """
    p = np.atleast_2d(np.asarray(points, float))
    c = np.atleast_2d(np.asarray(centers, float))
    n = np.atleast_2d(np.asarray(axes, float))
    a = np.atleast_1d(np.asarray(radii, float))
    i = np.atleast_1d(np.asarray(currents, float))
    d = p[None, :, :] - c[:, None, :]  # (L, P, 3)
    z = np.einsum('lpk,lk->lp', d, n)
    rvec = d - z[..., None] * n[:, None, :]
    rho = np.sqrt(np.einsum('lpk,lpk->lp', rvec, rvec))
    br_rho, bz = loop_field_components(rho, z, a[:, None], i[:, None])
    b = br_rho[..., None] * rvec + bz[..., None] * n[:, None, :]
    return b.sum(axis=0) if sum_loops else b
