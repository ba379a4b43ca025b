"""Force and moment on circular loops in the field of other loops (the paper's Eq. 9).

F = sum over target loops of  I_t * (closed integral of dl x B)  where B is the closed-form field of every
source loop (:mod:`msbs_core.physics.loop_field`); the moment about a point O is the integral of
(p - O) x (I_t dl x B).  The loop integral is the trapezoidal rule in the loop angle: the integrand is periodic
and analytic, so the error falls like exp(-n * s), s being the half-width of the strip of analyticity, about
ln(1 + d/a_t) for a source wire at distance d from a target loop of radius a_t.  :func:`quadrature_order`
picks n for a 1e-13 relative error from that estimate; the tests check the convergence.

Wrenches are linear in the source currents, so :class:`WrenchEvaluator` returns the (6, L) matrix of wrench per
ampere-turn of each source at a given pose of the target body: the rig's simulation reuses it for any currents.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from msbs_core.physics.loop_field import MU0_OVER_2PI, components_flat, loop_field


@dataclass(frozen=True)
class LoopSet:
    """L circular filament loops.

    Attributes:
        centers: (L, 3) m.
        axes: (L, 3) unit normals (current right-handed about them).
        radii: (L,) m, > 0.
        currents: (L,) ampere-turns N*I, A.
    """

    centers: np.ndarray
    axes: np.ndarray
    radii: np.ndarray
    currents: np.ndarray

    def __post_init__(self) -> None:
        c = np.atleast_2d(np.asarray(self.centers, float))
        n = np.atleast_2d(np.asarray(self.axes, float))
        a = np.atleast_1d(np.asarray(self.radii, float))
        i = np.atleast_1d(np.asarray(self.currents, float))
        count = c.shape[0]
        for name, arr, shape in (('centers', c, (count, 3)), ('axes', n, (count, 3)),
                                 ('radii', a, (count,)), ('currents', i, (count,))):
            if arr.shape != shape:
                msg = f'LoopSet.{name} must have shape {shape}, got {arr.shape}'
                raise ValueError(msg)
        norms = np.linalg.norm(n, axis=1)
        if np.any(norms == 0) or not np.all(np.isfinite(n)):
            raise ValueError('LoopSet.axes must be finite non-zero vectors')
        if np.any(a <= 0) or not np.all(np.isfinite(a)):
            raise ValueError(f'LoopSet.radii must be finite and > 0, got {a}')
        object.__setattr__(self, 'centers', c)
        object.__setattr__(self, 'axes', n / norms[:, None])
        object.__setattr__(self, 'radii', a)
        object.__setattr__(self, 'currents', i)

    def __len__(self) -> int:
        return self.centers.shape[0]

    def transformed(self, rotation: np.ndarray, translation: np.ndarray) -> LoopSet:
        """The loops moved rigidly: x -> R x + t."""
        r = np.asarray(rotation, float)
        return LoopSet(self.centers @ r.T + np.asarray(translation, float), self.axes @ r.T, self.radii,
                       self.currents)

    def with_currents(self, currents: np.ndarray) -> LoopSet:
        return LoopSet(self.centers, self.axes, self.radii, currents)

    @staticmethod
    def concat(*sets: LoopSet) -> LoopSet:
        return LoopSet(np.concatenate([s.centers for s in sets]), np.concatenate([s.axes for s in sets]),
                       np.concatenate([s.radii for s in sets]), np.concatenate([s.currents for s in sets]))


def perpendicular_bases(axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit u, v with (u, v, axis) right-handed, for (L, 3) unit axes."""
    n = np.atleast_2d(axes)
    helper = np.where(np.abs(n[:, [0]]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    u = np.cross(helper, n)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(n, u)
    return u, v


def loop_points(loops: LoopSet, n_quad: int) -> tuple[np.ndarray, np.ndarray]:
    """Trapezoid nodes on each loop and the matching weighted line elements.

    Returns:
        points (L, n, 3) m and dl (L, n, 3) m: dl already carries the weight 2 pi / n, so that
        sum(f(p) x dl) is the trapezoid rule for the closed integral of f x dl.
    """
    u, v = perpendicular_bases(loops.axes)
    phi = 2.0 * np.pi * np.arange(n_quad) / n_quad
    cos, sin = np.cos(phi)[None, :, None], np.sin(phi)[None, :, None]
    a = loops.radii[:, None, None]
    radial = cos * u[:, None, :] + sin * v[:, None, :]
    tangent = -sin * u[:, None, :] + cos * v[:, None, :]
    points = loops.centers[:, None, :] + a * radial
    dl = a * tangent * (2.0 * np.pi / n_quad)
    return points, dl


def wire_distance(points: np.ndarray, loops: LoopSet) -> np.ndarray:
    """Distance from each point (P, 3) to the nearest wire of the loops, (P,)."""
    d = points[None, :, :] - loops.centers[:, None, :]
    z = np.einsum('lpk,lk->lp', d, loops.axes)
    rho = np.sqrt(np.maximum(np.einsum('lpk,lpk->lp', d, d) - z * z, 0.0))
    return np.sqrt((rho - loops.radii[:, None]) ** 2 + z * z).min(axis=0)


def quadrature_order(target: LoopSet, sources: LoopSet, tol: float = 1e-13, minimum: int = 16,
                     maximum: int = 8192) -> int:
    """Trapezoid order for the loop integral over the targets to reach about ``tol`` relative error."""
    probe, _ = loop_points(target, 64)
    gap = wire_distance(probe.reshape(-1, 3), sources).min()
    strip = np.log1p(gap / target.radii.max())
    if strip <= 0:
        raise ValueError('a target loop touches a source wire; the force is singular there')
    n = int(np.ceil(np.log(1.0 / tol) / strip)) + 8
    return int(min(max(n, minimum), maximum))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (faster than np.cross for small arrays)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def loop_wrench_matrix(target: LoopSet, sources: LoopSet, moment_point, n_quad: int | None = None) -> np.ndarray:
    """Wrench on all target loops per ampere-turn of each source, (6, L_sources).

    Column j is [F; M] (N, N*m, moment about ``moment_point``) exerted on the whole target set (with its own
    currents) by source j carrying one ampere-turn.  Multiply by the source currents to get the wrench.
    """
    if n_quad is None:
        n_quad = quadrature_order(target, sources)
    pts, dl = loop_points(target, n_quad)
    idl = dl * target.currents[:, None, None]
    pts, idl = pts.reshape(-1, 3), idl.reshape(-1, 3)
    b = loop_field(pts, sources.centers, sources.axes, sources.radii, np.ones(len(sources)), sum_loops=False)
    df = _cross(idl[None, :, :], b)  # (L, P, 3)
    force = df.sum(axis=1)
    torque = _cross((pts - np.asarray(moment_point, float))[None, :, :], df).sum(axis=1)
    return np.concatenate([force.T, torque.T], axis=0)


def loop_wrench(target: LoopSet, sources: LoopSet, moment_point, n_quad: int | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """Force (3,) N and moment (3,) N*m about ``moment_point`` on the target loops from the source loops."""
    w = loop_wrench_matrix(target, sources, moment_point, n_quad) @ sources.currents
    return w[:3], w[3:]


def _cross_matrices(v: np.ndarray) -> np.ndarray:
    """[v]_x for (P, 3) vectors, (P, 3, 3): [v]_x w = v x w."""
    out = np.zeros((v.shape[0], 3, 3))
    out[:, 0, 1], out[:, 0, 2] = -v[:, 2], v[:, 1]
    out[:, 1, 0], out[:, 1, 2] = v[:, 2], -v[:, 0]
    out[:, 2, 0], out[:, 2, 1] = -v[:, 1], v[:, 0]
    return out


#: branch threshold of the evaluator's field kernel (field error <= 1.2e-11 of |B|, well inside the 1e-10 force
#: target; see loop_field.components_flat)
FAST_SMALL_M = 0.01


class WrenchEvaluator:
    """Fast repeated wrench evaluation of a rigid body of loops among fixed source loops.

    The body's loops are given in its body frame; the quadrature nodes are built once.  ``matrix(R, t)`` is the
    (6, L) wrench per source ampere-turn on the body at pose (R, t) (body -> rig: x_rig = R x_body + t), moments
    about the body origin t, both in the rig frame.

    Why it is fast: the field of source l at node p is b = s (p - c_l) + g n_l with s = B_rho / rho and
    g = B_z - s z (see :mod:`msbs_core.physics.loop_field`), and the wrench of node p is linear in b,
    w_p = Op_p b with Op_p = [[I dl]_x ; [arm]_x [I dl]_x].  Working in the body frame, Op_p and Op_p arm_p are
    constants, so the whole wrench is three (L, P) x (P, k) matrix products of the scalar fields s and g:
    no (L, P, 3) array is ever built.
    """

    def __init__(self, body: LoopSet, sources: LoopSet, n_quad: int) -> None:
        self.body = body
        self.sources = sources
        self.n_quad = int(n_quad)
        pts, dl = loop_points(body, self.n_quad)
        arm = pts.reshape(-1, 3)
        idl = (dl * body.currents[:, None, None]).reshape(-1, 3)
        cross_idl = _cross_matrices(idl)
        op = np.concatenate([cross_idl, _cross_matrices(arm) @ cross_idl], axis=1)  # (P, 6, 3)
        self._arm = arm
        self._arm2 = np.einsum('pk,pk->p', arm, arm)
        self._op_arm = np.einsum('pij,pj->pi', op, arm)  # (P, 6)
        self._op = op.reshape(-1, 18)  # (P, 18)
        self._radius = sources.radii[:, None]
        self._c0 = np.full((len(sources), arm.shape[0]), MU0_OVER_2PI)

    def node_table(self) -> np.ndarray:
        """(P, 28) the body-frame constants of every quadrature node, for the compiled coil model
        (``kernel.loop.coil_wrench``): arm (3) m, |arm|^2, Op arm (6), Op (18, row-major 6 x 3)."""
        return np.ascontiguousarray(np.concatenate([self._arm, self._arm2[:, None], self._op_arm, self._op], axis=1))

    def matrix(self, rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
        r = np.asarray(rotation, float)
        s = self.sources
        # sources seen from the body frame
        c = (s.centers - np.asarray(translation, float)) @ r  # R^T (c - t), (L, 3)
        n = s.axes @ r
        proj = self._arm @ np.concatenate([n, c], axis=0).T  # (P, 2L)
        count = len(s)
        z = (proj[:, :count] - np.einsum('lk,lk->l', c, n)).T  # (L, P)
        d2 = self._arm2[None, :] - 2.0 * proj[:, count:].T + np.einsum('lk,lk->l', c, c)[:, None]
        rho = np.sqrt(np.maximum(d2 - z * z, 0.0))
        a = np.broadcast_to(self._radius, z.shape)
        sr, bz = components_flat(rho.ravel(), z.ravel(), a.ravel(), self._c0.ravel(), small_m=FAST_SMALL_M)
        sr = sr.reshape(z.shape)
        g = bz.reshape(z.shape) - sr * z
        w = sr @ self._op_arm  # (L, 6)
        w += np.einsum('lij,lj->li', (g @ self._op).reshape(count, 6, 3), n)
        w -= np.einsum('lij,lj->li', (sr @ self._op).reshape(count, 6, 3), c)
        return np.concatenate([r @ w[:, :3].T, r @ w[:, 3:].T], axis=0)
