"""Allocation: a 6-DOF wrench demand (rig frame, N and N m) -> 8 coil current commands (A).

Minimum-norm solution: ``i = B^+ w`` with B the 6x8 current columns of the derivative table (B has full row
rank for the paper's rig, so ``B @ i = w`` exactly, with the smallest sum of squared currents, which is also
least coil heating).

Saturation strategy: if a current would exceed the limit, the whole current vector is scaled down uniformly
until the largest one sits at the limit.  That keeps the direction of the demanded wrench (every axis gets the
same fraction of its demand) instead of letting per-coil clipping rotate it into axes that did not ask for it;
the loops then see a weaker but not a wrong actuator, and ``saturated`` tells the caller it happened.  The
amplifier clips per coil as well (hardware limit), which after this scaling never acts.
"""
from __future__ import annotations

import numpy as np

from msbs_core.components.amplifier import CurrentLimit
from msbs_core.errors import InputError


class Allocator:
    """Pseudo-inverse allocation with uniform scaling at the current limit.

    Args:
        current_gain: 6x8 B (wrench = B @ currents), SI, rig frame.  limit: A per coil (inf = none).
    """

    limit = CurrentLimit()

    def __init__(self, current_gain: np.ndarray, limit: float = float('inf')) -> None:
        B = np.asarray(current_gain, dtype=float)
        if B.shape != (6, 8):
            raise InputError(f'allocation: current gain B must be 6x8, got {B.shape}')
        if np.linalg.matrix_rank(B) < 6:
            raise InputError('allocation: current gain B has rank < 6; the coils cannot produce every wrench')
        self.B = B
        self.pinv = np.linalg.pinv(B)
        self.limit = limit
        self._rows = tuple(tuple(float(v) for v in row) for row in self.pinv)
        self._rows_array = np.array(self._rows)  # (8, 6), row c = coil c
        self.saturated = False
        self.scale = 1.0  #: factor applied at the last call (1 = no saturation)

    def allocate_list(self, w: tuple[float, ...]) -> list[float]:
        """:meth:`allocate` on floats (hot loop); sets ``self.saturated``."""
        w0, w1, w2, w3, w4, w5 = w
        i = [r[0] * w0 + r[1] * w1 + r[2] * w2 + r[3] * w3 + r[4] * w4 + r[5] * w5 for r in self._rows]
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

    def allocate(self, wrench: np.ndarray) -> np.ndarray:
        """Wrench demand (6,) -> current commands (8,) A."""
        w = np.asarray(wrench, dtype=float).reshape(6)
        if not np.all(np.isfinite(w)):
            raise InputError(f'allocation: wrench demand must be finite, got {w.tolist()}')
        return np.array(self.allocate_list(tuple(w.tolist())))

    def allocate_array(self, w: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray | float, np.ndarray]:
        """:meth:`allocate_list` for N wrenches at once (the batch): ``w`` six (N,) arrays, one per axis ->
        (currents (N, 8) A, scale (N,) or 1.0, saturated (N,) bool), the same operations per wrench."""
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
