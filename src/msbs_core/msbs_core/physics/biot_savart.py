"""Discretised Biot-Savart (Eq. 10/11) and Lorentz force (Eq. 7/9) on polylines: the brute-force cross-check.

A circular loop is replaced by a closed polygon of M straight segments; its field is the sum of the exact field
of each finite straight segment (or, cruder, the midpoint rule on each segment), and the force and moment on a
target loop are the sum of ``I dl x B`` over the target's segments, evaluated at the segment midpoints.  Nothing
here uses elliptic integrals, so it is independent of :mod:`msbs_core.physics.loop_field`; it converges like
``O(1/M^2)`` (the inscribed polygon) and is only meant for tests and for a user who wants to check a number.

Finite straight segment from ``A`` to ``B`` carrying ``I`` (Biot-Savart integrated in closed form), field point
``P``, ``r1 = A - P``, ``r2 = B - P``:

    B = mu0 I / (4 pi) * (r1 x r2) (|r1| + |r2|) / (|r1| |r2| (|r1| |r2| + r1 . r2))

(e.g. Hanson & Hirshman, Phys. Plasmas 9, 4410 (2002), Eq. 8).  On the segment itself it is 0/0 (nan).
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

from msbs_core.errors import InputError

#: mu0 / (4 pi), exact for the paper's mu0 = 4 pi 1e-7 T m / A
MU0_OVER_4PI = 1e-7

#: float64 elements per temporary (points x segments x 3) block; bounds the memory of a call to ~100 MB
_BLOCK_ELEMENTS = 4_000_000


class LoopLike(Protocol):
    """Anything with the four arrays of :class:`msbs_core.physics.loop_force.LoopSet`."""

    centers: np.ndarray  #: (L, 3) m
    axes: np.ndarray  #: (L, 3) unit normals, current right-handed about them
    radii: np.ndarray  #: (L,) m
    currents: np.ndarray  #: (L,) ampere-turns


def perpendicular_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (u, v) with u x v = axis/|axis|: a right-handed frame in the plane of a loop.

    Args:
        axis: (3,) loop normal (need not be unit length, must not be zero).

    Returns:
        u, v: (3,) each, orthonormal, so that ``cos(t) u + sin(t) v`` runs right-handed about ``axis``.
    """
    n = np.asarray(axis, float)
    norm = np.linalg.norm(n)
    if not np.isfinite(norm) or norm == 0.0:
        msg = f'loop axis must be a finite non-zero 3-vector, got {axis!r}'
        raise InputError(msg)
    n = n / norm
    helper = np.zeros(3)
    helper[np.argmin(np.abs(n))] = 1.0  # the coordinate axis least parallel to n: well-conditioned cross product
    u = np.cross(n, helper)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    return u, v


def loop_polyline(center: np.ndarray, axis: np.ndarray, radius: float, n_segments: int,
                  phase: float = 0.0) -> np.ndarray:
    """Vertices of the closed polygon inscribed in a circular loop.

    Args:
        center: (3,) loop centre, m.
        axis: (3,) loop normal; the vertices run right-handed about it.
        radius: loop radius, m (> 0).
        n_segments: number of straight segments M (>= 3).
        phase: angle of the first vertex from ``u`` of :func:`perpendicular_basis`, rad.

    Returns:
        (M + 1, 3) vertices in metres, the last equal to the first.
    """
    if int(n_segments) != n_segments or n_segments < 3:
        msg = f'n_segments must be an integer >= 3, got {n_segments!r}'
        raise InputError(msg)
    if not radius > 0:
        msg = f'loop radius must be > 0 m, got {radius!r}'
        raise InputError(msg)
    u, v = perpendicular_basis(axis)
    t = phase + 2.0 * np.pi * np.arange(int(n_segments) + 1) / int(n_segments)
    pts = np.asarray(center, float) + radius * (np.cos(t)[:, None] * u + np.sin(t)[:, None] * v)
    pts[-1] = pts[0]  # closed exactly, not up to rounding of cos(2 pi)
    return pts


def segment_field(points: np.ndarray, starts: np.ndarray, ends: np.ndarray, currents: np.ndarray,
                  method: str = 'exact') -> np.ndarray:
    """Flux density of S straight current segments at P points, summed over the segments.

    Args:
        points: (P, 3) field points, m.
        starts, ends: (S, 3) segment end points, m; the current flows from ``starts`` to ``ends``.
        currents: (S,) or scalar, A.
        method: ``'exact'`` (closed form of the finite segment) or ``'midpoint'`` (one Biot-Savart term
            ``I dl x R / |R|^3`` from the segment midpoint).

    Returns:
        (P, 3) B in tesla.  A point on a segment gives nan (exact) or inf (midpoint at the midpoint).
    """
    p = np.atleast_2d(np.asarray(points, float))
    a = np.atleast_2d(np.asarray(starts, float))
    b = np.atleast_2d(np.asarray(ends, float))
    cur = np.broadcast_to(np.asarray(currents, float), (a.shape[0],))
    if method not in ('exact', 'midpoint'):
        msg = f"method must be 'exact' or 'midpoint', got {method!r}"
        raise InputError(msg)
    out = np.zeros_like(p)
    block = max(1, _BLOCK_ELEMENTS // (3 * max(1, a.shape[0])))
    for lo in range(0, p.shape[0], block):
        q = p[lo:lo + block, None, :]  # (p, 1, 3)
        if method == 'exact':
            r1 = a[None, :, :] - q
            r2 = b[None, :, :] - q
            n1 = np.linalg.norm(r1, axis=-1)
            n2 = np.linalg.norm(r2, axis=-1)
            n12 = n1 * n2
            dot = np.einsum('psk,psk->ps', r1, r2)
            c = np.cross(r1, r2)
            # |r1||r2| + r1.r2 cancels when the point is near the segment (dot -> -|r1||r2|); there it equals
            # |r1 x r2|^2 / (|r1||r2| - r1.r2), which does not
            with np.errstate(divide='ignore', invalid='ignore'):
                den = np.where(dot >= 0.0, n12 + dot, np.einsum('psk,psk->ps', c, c) / (n12 - dot))
                f = cur * (n1 + n2) / (n12 * den)
            out[lo:lo + block] = MU0_OVER_4PI * np.einsum('ps,psk->pk', f, c)
        else:
            dl = b - a
            r = q - 0.5 * (a + b)[None, :, :]  # from the source element to the field point
            inv3 = np.linalg.norm(r, axis=-1) ** -3
            out[lo:lo + block] = MU0_OVER_4PI * np.einsum('ps,psk->pk', cur * inv3, np.cross(dl[None, :, :], r))
    return out


def _loop_segments(loops: LoopLike, n_segments: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All loops as one list of (start, end, current) segments, M per loop."""
    centers = np.atleast_2d(np.asarray(loops.centers, float))
    axes = np.atleast_2d(np.asarray(loops.axes, float))
    radii = np.atleast_1d(np.asarray(loops.radii, float))
    currents = np.atleast_1d(np.asarray(loops.currents, float))
    verts = [loop_polyline(c, n, r, n_segments) for c, n, r in zip(centers, axes, radii, strict=True)]
    starts = np.concatenate([v[:-1] for v in verts])
    ends = np.concatenate([v[1:] for v in verts])
    cur = np.repeat(currents, int(n_segments))
    return starts, ends, cur


class _Loops:
    """A minimal LoopLike built from arrays (so this module needs nothing from loop_force)."""

    def __init__(self, centers, axes, radii, currents) -> None:
        self.centers = np.atleast_2d(np.asarray(centers, float))
        self.axes = np.atleast_2d(np.asarray(axes, float))
        self.radii = np.atleast_1d(np.asarray(radii, float))
        self.currents = np.atleast_1d(np.asarray(currents, float))


def loop_field_polyline(points: np.ndarray, centers: np.ndarray, axes: np.ndarray, radii: np.ndarray,
                        currents: np.ndarray, n_segments: int = 1024, method: str = 'exact') -> np.ndarray:
    """Field of L circular loops, each replaced by its inscribed M-gon (same arguments as ``loop_field``).

    Args:
        points: (P, 3) m.  centers: (L, 3) m.  axes: (L, 3) unit normals.  radii: (L,) m.
        currents: (L,) ampere-turns.  n_segments: M per loop.  method: see :func:`segment_field`.

    Returns:
        (P, 3) B in tesla; the relative error against the true circle is about (2 pi / M)^2 / 6 near the loop.
    """
    starts, ends, cur = _loop_segments(_Loops(centers, axes, radii, currents), n_segments)
    return segment_field(points, starts, ends, cur, method=method)


def polyline_wrench(target: LoopLike, sources: LoopLike, moment_point: np.ndarray, n_segments: int = 1024,
                    source_segments: int | None = None,
                    field: Callable[[np.ndarray], np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Force and moment on all target loops from all source loops, by summing ``I dl x B`` over polygon segments.

    The target loops are cut into ``n_segments`` straight segments each; the field at each segment midpoint is the
    exact straight-segment Biot-Savart sum of the source loops cut into ``source_segments`` segments (default:
    ``n_segments``), or ``field(points (Q, 3)) -> (Q, 3)`` if given (e.g. the analytic ``loop_field`` of the
    sources, to test only the quadrature over the target).

    Args:
        target, sources: LoopSet-like (centers (L, 3) m, axes (L, 3), radii (L,) m, currents (L,) A-turns).
        moment_point: (3,) point the moment is taken about, m.
        n_segments: segments per target loop.
        source_segments: segments per source loop.
        field: optional field function replacing the polyline sources.

    Returns:
        force (3,) in N and torque (3,) in N m about ``moment_point``.
    """
    starts, ends, cur = _loop_segments(target, n_segments)
    mids = 0.5 * (starts + ends)
    if field is None:
        s_starts, s_ends, s_cur = _loop_segments(sources, source_segments or n_segments)
        b = segment_field(mids, s_starts, s_ends, s_cur)
    else:
        b = np.asarray(field(mids), float)
    df = cur[:, None] * np.cross(ends - starts, b)
    arm = mids - np.asarray(moment_point, float)
    return df.sum(axis=0), np.cross(arm, df).sum(axis=0)
