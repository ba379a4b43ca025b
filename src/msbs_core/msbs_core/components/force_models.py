"""Force models: the magnetic wrench on the model from pose and coil currents (rig frame, SI).

``wrench(position (3,) m, quaternion (4,) [x, y, z, w], currents (n_coils,) A) -> (6,) [Fx, Fy, Fz, Mx, My, Mz]``
(N, N m about the CoM, rig frame; gravity and external loads are the plant's).  :class:`LinearForceModel`: the
derivative table (paper Table 3, the state-space model of Sec. 3.3); :class:`CoilForceModel`: the coil model
(Eqs. 9-12) at the actual pose.  The protocol, the inlined fast path and the per-period coil evaluation:
``src/msbs_core/docs/force_models.md``.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from msbs_core.components import rotation
from msbs_core.components.rk4_code import SCALAR, ScalarDialect
from msbs_core.errors import ConfigError
from msbs_core.rig.paper import DerivativeTable

PoseFunction = Callable[[float, float, float, float, float, float, float], tuple[float, ...]]


class ForceModel(Protocol):
    """What the plant needs from a force model (``docs/force_models.md``)."""

    def wrench(self, position: np.ndarray, quaternion: np.ndarray, currents: np.ndarray) -> np.ndarray: ...

    def prepare(self, currents: np.ndarray) -> PoseFunction: ...


class LinearForceModel:
    """The derivative-table force model (the paper's state-space model, Table 3).

    Args:
        table: derivative table (``.stiffness`` 6x6 K, ``.current_gain`` 6 x n_coils B; SI, REP 103).
        equilibrium: (6,) pose [x, y, z, roll, pitch, yaw] (m, rad) about which the table was taken.
        weight: N, the upward magnetic force at the equilibrium with the bias currents (= m g for a floating model).
        bias: (n_coils,) A the table was taken at (a rig of coils alone holds the weight with them); None: zero.
    """

    def __init__(self, table: DerivativeTable, equilibrium: np.ndarray, weight: float,
                 bias: np.ndarray | None = None) -> None:
        self.table = table
        self.K = np.array(table.stiffness, dtype=float)
        self.B = np.array(table.current_gain, dtype=float)
        self.equilibrium = np.asarray(equilibrium, dtype=float).reshape(6)
        self.weight = float(weight)
        self._q_eq_conj = rotation.quat_conj(rotation.quat_from_rpy(*self.equilibrium[3:]))
        self._w0 = np.array([0.0, 0.0, self.weight, 0.0, 0.0, 0.0])
        if bias is not None:  # wrench = W0 + K dpose + B (i - bias)
            self._w0 = self._w0 - self.B @ np.asarray(bias, dtype=float)

    @property
    def offset(self) -> np.ndarray:
        """(6,) N, N m: the wrench at the equilibrium with zero currents, W0 (``wrench = W0 + K dpose + B i``)."""
        return self._w0

    @property
    def equilibrium_conjugate(self) -> np.ndarray:
        """(4,) [x, y, z, w]: conjugate of the equilibrium attitude (the rotation vector is taken from q q_eq*)."""
        return self._q_eq_conj

    def dpose(self, position: np.ndarray, quaternion: np.ndarray) -> np.ndarray:
        """(6,) deviation from the equilibrium: position (m) and rig-side rotation vector (rad)."""
        q_rel = rotation.quat_multiply(np.asarray(quaternion, dtype=float), self._q_eq_conj)
        return np.concatenate([np.asarray(position, dtype=float) - self.equilibrium[:3],
                               rotation.rotvec_from_quat(q_rel)])

    def wrench(self, position: np.ndarray, quaternion: np.ndarray, currents: np.ndarray) -> np.ndarray:
        """Magnetic wrench (6,) N, N m, rig frame (reference implementation, numpy)."""
        return self._w0 + self.K @ self.dpose(position, quaternion) + self.B @ np.asarray(currents, dtype=float)

    def inline_source(self, d: ScalarDialect = SCALAR) -> list[str]:
        """Python source lines computing ``fx, fy, fz, mx, my, mz`` from the pose names ``px..qw`` in dialect ``d``
        (:mod:`~msbs_core.components.rk4_code`), with the table's numbers written out and its zero entries
        dropped; ``c0..c5`` are the per-period constant part (:meth:`constant_wrench` plus external wrench and
        weight).  Assigns only names starting with ``_l`` and the six outputs; :meth:`wrench` is its reference.
        """
        n = d.num
        ex, ey, ez = (float(v) for v in self.equilibrium[:3])
        cx, cy, cz, cw = (float(v) for v in self._q_eq_conj)
        lines = [f'_ldx = px - {n(ex)}', f'_ldy = py - {n(ey)}', f'_ldz = pz - {n(ez)}']
        if abs(cw) == 1.0 and cx == cy == cz == 0.0:
            lines.append('_lx, _ly, _lz, _lw = qx, qy, qz, qw')
        else:
            lines.append(f'_lax, _lay, _laz, _law = {n(cx)}, {n(cy)}, {n(cz)}, {n(cw)}')
            lines.append('_lx, _ly, _lz, _lw = (qw*_lax + qx*_law + qy*_laz - qz*_lay, '
                         'qw*_lay - qx*_laz + qy*_law + qz*_lax, qw*_laz + qx*_lay - qy*_lax + qz*_law, '
                         'qw*_law - qx*_lax - qy*_lay - qz*_laz)')
        # rotation vector: rotation.rotvec_from_quat_s written out
        two = n(2.0)
        lines += d.when(f'_lw < {n(0.0)}', ['_lx', '_ly', '_lz', '_lw'], ['-_lx', '-_ly', '-_lz', '-_lw'])
        lines += ['_ls = sqrt(_lx*_lx + _ly*_ly + _lz*_lz)']
        lines += d.select('_lf', f'_ls < {n(1e-8)}', f'{two}/_lw', f'{two}*atan2(_ls, _lw)/_ls')
        lines += ['_lrx = _lx*_lf', '_lry = _ly*_lf', '_lrz = _lz*_lf']
        names = ['_ldx', '_ldy', '_ldz', '_lrx', '_lry', '_lrz']
        for f, out in enumerate(('fx', 'fy', 'fz', 'mx', 'my', 'mz')):
            terms = [f'{n(c)}*{name}' for c, name in zip(self.K[f], names, strict=True) if c != 0.0]
            lines.append(f'{out} = c{f} + ' + (' + '.join(terms) if terms else n(0.0)))
        return lines

    def constant_wrench(self, currents: np.ndarray) -> np.ndarray:
        """The part of the wrench constant while the currents are held, W0 + B @ currents: (6,) for currents
        (n_coils,) A, (N, 6) for (N, n_coils) (the batch: the same matrix-vector product per row)."""
        i = np.asarray(currents, dtype=float)
        if i.ndim == 2:
            return self._w0 + np.matmul(self.B, i[:, :, None])[:, :, 0]
        return self._w0 + self.B @ i

    def prepare(self, currents: np.ndarray) -> PoseFunction:
        """Stage function with the currents bound (``docs/force_models.md``)."""
        c = self.constant_wrench(currents)
        K = self.K
        dpose = self.dpose

        def stage(px: float, py: float, pz: float, qx: float, qy: float, qz: float, qw: float) -> tuple:
            return tuple((c + K @ dpose(np.array([px, py, pz]), np.array([qx, qy, qz, qw]))).tolist())

        return stage


class CoilForceModel:
    """Nonlinear force model: the rig's coil model evaluated at the actual pose and currents.

    Args:
        rig: a ``msbs_core.rig`` Rig: ``rig.wrench(position (3,), R (3x3), currents (n_coils,)) -> (6,)`` magnetic
            wrench about the CoM in the rig frame; ``rig.mass``, ``rig.inertia``, ``rig.equilibrium``,
            ``rig.derivative_table()``.
        stages: ``'period'`` (default: exact once per control period, ``docs/force_models.md``) or
            ``'exact'`` (exact at every RK4 stage).
    """

    def __init__(self, rig: Any, stages: str = 'period') -> None:
        for name in ('wrench', 'mass', 'inertia', 'equilibrium', 'derivative_table'):
            if not hasattr(rig, name):
                raise ConfigError('rig', name, 'missing on the rig object', 'the msbs_core.rig.Rig API')
        if stages not in ('period', 'exact'):
            raise ConfigError('plant', 'coil_stages', f'got {stages!r}', "'period' or 'exact'")
        self.rig = rig
        self.stages = stages
        #: K (6, 6) that carries the period's coil wrench through its RK4 stages ('period' stages)
        self.stiffness = np.asarray(rig.derivative_table().stiffness, dtype=float)

    def wrench(self, position: np.ndarray, quaternion: np.ndarray, currents: np.ndarray) -> np.ndarray:
        """Magnetic wrench (6,) N, N m, rig frame, from the coil model."""
        R = rotation.quat_to_matrix(quaternion)
        return np.asarray(self.rig.wrench(np.asarray(position, dtype=float), R, np.asarray(currents, dtype=float)),
                          dtype=float).reshape(6)

    def prepare(self, currents: np.ndarray) -> PoseFunction:
        """Stage function with the currents bound for one control period."""
        i = np.array(currents, dtype=float)
        rig_wrench = self.rig.wrench

        def exact(px: float, py: float, pz: float, qx: float, qy: float, qz: float, qw: float) -> tuple:
            R = rotation.quat_to_matrix((qx, qy, qz, qw))
            return tuple(np.asarray(rig_wrench(np.array([px, py, pz]), R, i), dtype=float).tolist())

        if self.stages == 'exact':
            return exact
        k = self.stiffness
        anchor: list = []

        def period(px: float, py: float, pz: float, qx: float, qy: float, qz: float, qw: float) -> tuple:
            if not anchor:  # the period's first stage is at its start state: evaluate the coil model there
                anchor.append((px, py, pz, qx, qy, qz, qw, np.array(exact(px, py, pz, qx, qy, qz, qw))))
                return tuple(anchor[0][7].tolist())
            ax, ay, az, bx, by, bz, bw, w0 = anchor[0]
            # small rotation from the anchor attitude, rig axes: vector part of q * conj(q0), doubled
            rx = 2.0 * (bw * qx - qw * bx - (qy * bz - qz * by))
            ry = 2.0 * (bw * qy - qw * by - (qz * bx - qx * bz))
            rz = 2.0 * (bw * qz - qw * bz - (qx * by - qy * bx))
            if bw * qw + bx * qx + by * qy + bz * qz < 0.0:
                rx, ry, rz = -rx, -ry, -rz
            return tuple((w0 + k @ np.array([px - ax, py - ay, pz - az, rx, ry, rz])).tolist())

        return period


def load_coil_rig(path: str | None = None) -> Any:
    """Load the physics lead's rig model (``msbs_core.rig.load_rig``); a clear ConfigError if it is missing."""
    try:
        from msbs_core import rig as rig_module
        load_rig = rig_module.load_rig
    except (ImportError, AttributeError):
        msg = ('the coil force model needs msbs_core.rig.load_rig (the coil rig model), which is not installed '
               'in this tree yet; use --model linear')
        raise ConfigError('msbs_core.rig', 'load_rig', msg) from None
    from msbs_core.paths import default_rig_file
    return load_rig(path if path is not None else default_rig_file())
