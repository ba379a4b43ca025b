"""Allocation: a 6-DOF wrench demand (rig frame, N and N m) -> n_coils coil current commands (A).

Minimum-norm solution: ``i = B^+ w`` with B the 6 x n_coils current columns of the derivative table (B must have
full row rank, else the rig is refused naming the missing DOF; then ``B @ i = w`` exactly, with the smallest sum
of squared currents, which is also least coil heating for equal coil resistances).

Saturation strategy: if a current would exceed the limit, the whole current vector is scaled down uniformly
until the largest one sits at the limit.  That keeps the direction of the demanded wrench (every axis gets the
same fraction of its demand) instead of letting per-coil clipping rotate it into axes that did not ask for it;
the loops then see a weaker but not a wrong actuator, and ``saturated`` tells the caller it happened.  The
amplifier clips per coil as well (hardware limit), which after this scaling never acts.
"""
from __future__ import annotations

import numpy as np

from msbs_core.components.amplifier import CurrentLimit
from msbs_core.errors import InputError, UncontrollableRigError

WRENCH_NAMES = ('fx', 'fy', 'fz', 'mx', 'my', 'mz')
#: a singular value of B below this fraction of the largest counts as zero (a direction the coils cannot push)
RANK_TOL = 1e-6


def missing_dofs(current_gain: np.ndarray, tol: float = RANK_TOL) -> list[str]:
    """The wrench directions (6,) B = d wrench / d currents cannot produce: one name per missing direction,
    the axis it is (``'mz'``) or its make-up (``'0.71 fx + 0.71 my'``); empty when B has rank 6.

    Forces (N/A) and moments (N m/A) are compared after scaling the moments by 10 cm, so a rig with weak moment
    authority is not called uncontrollable for the unit alone."""
    B = np.asarray(current_gain, dtype=float)
    scale = np.array([1.0] * 3 + [10.0] * 3)
    u, s, _ = np.linalg.svd(B * scale[:, None])
    s = np.concatenate([s, np.zeros(6 - s.size)]) if s.size < 6 else s
    top = s[0] if s.size and s[0] > 0 else 1.0
    out = []
    for k in range(6):
        if s[k] > tol * top:
            continue
        v = scale * u[:, k]  # u' S B = 0: the unreachable wrench direction in N and N m is S u
        v = v / v[int(np.argmax(np.abs(v)))]
        terms = [f'{c:+.2f} {n}' for c, n in zip(v, WRENCH_NAMES, strict=True) if abs(c) >= 0.05]
        out.append(WRENCH_NAMES[int(np.argmax(np.abs(v)))] if len(terms) == 1 else ' '.join(terms).lstrip('+'))
    return out


def check_controllable(current_gain: np.ndarray, where: str = 'rig') -> None:
    """UncontrollableRigError naming the missing DOF if the coils cannot produce every wrench."""
    B = np.asarray(current_gain, dtype=float)
    missing = missing_dofs(B)
    if missing:
        raise UncontrollableRigError(f'{where}: not controllable: the {B.shape[1]} coil currents produce no '
                                     f'{" and no ".join(missing)} (rank of B {6 - len(missing)} < 6); expected '
                                     'coils whose current columns span all six wrench components')


class Allocator:
    """Pseudo-inverse allocation with uniform scaling at the current limit.

    Args:
        current_gain: 6 x n_coils B (wrench = B @ currents), SI, rig frame.  limit: A per coil (inf = none).
        where: names the rig in an error.  bias: (n_coils,) A added to every allocation (a rig of coils alone
        holds the weight with them); the scaling at the limit then shrinks the part above the bias.
    """

    limit = CurrentLimit()

    def __init__(self, current_gain: np.ndarray, limit: float = float('inf'), where: str = 'allocation',
                 bias: np.ndarray | None = None) -> None:
        B = np.asarray(current_gain, dtype=float)
        if B.ndim != 2 or B.shape[0] != 6 or B.shape[1] < 1:
            raise InputError(f'allocation: current gain B must be 6 x n_coils, got {B.shape}')
        check_controllable(B, where)
        self.B = B
        self.pinv = np.linalg.pinv(B)
        self.limit = limit
        self._rows = tuple(tuple(float(v) for v in row) for row in self.pinv)
        self._rows_array = np.array(self._rows)  # (n_coils, 6), row c = coil c
        self.n_coils = B.shape[1]
        self.bias = None if bias is None else tuple(float(v) for v in np.asarray(bias, float).reshape(self.n_coils))
        self.saturated = False
        self.scale = 1.0  #: factor applied at the last call (1 = no saturation)

    def allocate_list(self, w: tuple[float, ...]) -> list[float]:
        """:meth:`allocate` on floats (hot loop); sets ``self.saturated``."""
        w0, w1, w2, w3, w4, w5 = w
        i = [r[0] * w0 + r[1] * w1 + r[2] * w2 + r[3] * w3 + r[4] * w4 + r[5] * w5 for r in self._rows]
        if self.bias is not None:
            return self._allocate_biased(i)
        peak = max(max(i), -min(i))
        limit = self.limit
        if peak > limit:
            s = limit / peak
            i = [v * s for v in i]
            self.saturated = True
            self.scale = s
        else:
            self.saturated = False
            self.scale = 1.0
        return i

    def _allocate_biased(self, d: list[float]) -> list[float]:
        """bias + s d with the largest s <= 1 keeping every coil within the limit."""
        limit = self.limit
        s = 1.0
        for b, v in zip(self.bias, d, strict=True):
            if v > 0.0 and b + v > limit:
                s = min(s, max(0.0, (limit - b) / v))
            elif v < 0.0 and b + v < -limit:
                s = min(s, max(0.0, (limit + b) / -v))
        self.saturated = s < 1.0
        self.scale = s
        return [b + s * v for b, v in zip(self.bias, d, strict=True)]

    def allocate(self, wrench: np.ndarray) -> np.ndarray:
        """Wrench demand (6,) -> current commands (n_coils,) A."""
        w = np.asarray(wrench, dtype=float).reshape(6)
        if not np.all(np.isfinite(w)):
            raise InputError(f'allocation: wrench demand must be finite, got {w.tolist()}')
        return np.array(self.allocate_list(tuple(w.tolist())))

    def allocate_array(self, w: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray | float, np.ndarray]:
        """:meth:`allocate_list` for N wrenches at once (the batch): ``w`` six (N,) arrays, one per axis ->
        (currents (N, n_coils) A, scale (N,) or 1.0, saturated (N,) bool), the same operations per wrench."""
        if self.bias is not None:
            raise InputError('allocation: bias currents are not modelled in the batch; run the seeds one by one')
        rows = self._rows_array
        i = rows[:, 0] * w[0][:, None]
        for j in range(1, 6):
            i = i + rows[:, j] * w[j][:, None]
        peak = np.maximum(i.max(axis=1), -i.min(axis=1))
        limit = self.limit
        saturated = peak > limit
        if not saturated.any():
            return i, 1.0, saturated
        s = np.where(saturated, limit / peak, 1.0)
        return np.where(saturated[:, None], i * s[:, None], i), s, saturated
