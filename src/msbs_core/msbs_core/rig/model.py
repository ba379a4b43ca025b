"""The rig as coils: magnetic wrench on the model, weight equilibrium, derivative table, state space.

All sources (any number of electromagnets and permanent magnets) and the model's magnets are circular loops
(paper Sec. 3.2, Table 2); the wrench is the loop integral of Eq. 9 (:mod:`msbs_core.physics.loop_force`).
Poses: position of the model's centre of mass in the rig frame (m) and a rotation matrix R (body -> rig).
``pose6`` is (x, y, z, roll, pitch, yaw) with the angles REP 103 roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)).
Derivatives with respect to the attitude (Table 3's dthX, dthY, dthZ rows) are taken for small rotations about
the rig axes through the centre of mass, R = exp([dtheta]x) R0, which agree with roll/pitch/yaw to first order
at the level equilibrium.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from msbs_core import units
from msbs_core.errors import MsbsError
from msbs_core.paths import default_rig_file
from msbs_core.physics.loop_field import loop_field
from msbs_core.physics.loop_force import LoopSet, WrenchEvaluator, quadrature_order
from msbs_core.physics.magnets import one_loop_magnet, stacked_magnet
from msbs_core.rig.paper import DerivativeTable
from msbs_core.rig.rig_file import MagnetSpec, RigSpec, load_rig_spec


class EquilibriumError(MsbsError):
    """No zero-current weight equilibrium was found from the given start."""


def rotation_from_pose6(pose6) -> np.ndarray:
    """R (body -> rig) from REP 103 roll, pitch, yaw (rad)."""
    roll, pitch, yaw = pose6[3], pose6[4], pose6[5]
    return Rotation.from_euler('ZYX', [yaw, pitch, roll]).as_matrix()


def pose6_from(position, rotation) -> np.ndarray:
    yaw, pitch, roll = Rotation.from_matrix(rotation).as_euler('ZYX')
    return np.array([*np.asarray(position, float), roll, pitch, yaw])


def _magnet_loops(m: MagnetSpec, model: str, layers: int) -> LoopSet:
    if model == 'stacked':
        return stacked_magnet(m.center, m.axis, m.outer_diameter, m.inner_diameter, m.thickness, m.remanence, layers)
    return one_loop_magnet(m.center, m.axis, m.outer_diameter, m.inner_diameter, m.thickness, m.remanence)


class Rig:
    """A magnetic suspension rig of circular coils and permanent magnets holding one magnetised model.

    Attributes:
        spec: the checked rig description.
        coil_names: names of the electromagnets, in current order (Table 3's dI0..dI7).
        mass: kg.  inertia: (3, 3) kg m^2, body frame.  gravity: m/s^2.
    """

    def __init__(self, spec: RigSpec, n_quad: int | None = None) -> None:
        self.spec = spec
        self.coil_names = tuple(c.name for c in spec.coils)
        self.n_coils = len(spec.coils)
        self.mass = spec.mass
        self.inertia = spec.inertia.copy()
        self.gravity = spec.gravity
        self.max_current = np.array([c.max_current for c in spec.coils])
        coils = LoopSet(np.array([c.center for c in spec.coils]), np.array([c.axis for c in spec.coils]),
                        np.array([c.radius for c in spec.coils]),
                        np.array([c.turns * spec.turns_factor for c in spec.coils]))
        pm_loops = [_magnet_loops(m, spec.magnet_model, spec.stacked_layers) for m in spec.magnets]
        self.coil_loops = coils  #: currents are ampere-turns per ampere of coil current
        self.magnet_loops = LoopSet.concat(*pm_loops) if pm_loops else None
        self.sources = LoopSet.concat(coils, self.magnet_loops) if pm_loops else coils
        self.body_loops = LoopSet.concat(*[_magnet_loops(m, spec.magnet_model, spec.stacked_layers)
                                           for m in spec.model_magnets])
        guess = np.asarray(spec.equilibrium_guess, float)
        if n_quad is None:
            n_quad = quadrature_order(self.body_loops.transformed(np.eye(3), guess), self.sources, tol=1e-13)
        self.n_quad = int(n_quad)
        self._evaluator = WrenchEvaluator(self.body_loops, self.sources, self.n_quad)
        # the evaluator gives wrench per ampere-turn of each source: scale coils to per ampere of coil current
        # (turns * turns_factor) and the magnets by their equivalent currents
        self._source_scale = self.sources.currents.copy()
        self._equilibrium: np.ndarray | None = None
        self._bias: np.ndarray | None = None

    # -- wrench -------------------------------------------------------------------------------------------------
    def wrench_parts(self, position, rotation) -> tuple[np.ndarray, np.ndarray]:
        """(G, w0): magnetic wrench = G @ currents + w0; G (6, n_coils) per ampere, w0 (6,) of the magnets.

        Force in N and moment about the model's CoM in N m, both in the rig frame.
        """
        m = self._evaluator.matrix(rotation, position) * self._source_scale
        return m[:, :self.n_coils], m[:, self.n_coils:].sum(axis=1)  # (6,) zeros without permanent magnets

    def kernel_tables(self) -> tuple[np.ndarray, np.ndarray]:
        """The wrench model as the compiled loop takes it (``kernel.loop.coil_wrench``): the body's quadrature
        nodes (P, 28) and the sources (L, 8): centre (3) m, unit axis (3), radius m, scale (ampere-turns per
        ampere of a coil's current; a magnet's equivalent current); the first ``n_coils`` are the coils."""
        s = self.sources
        src = np.column_stack([s.centers, s.axes, s.radii, self._source_scale])
        return self._evaluator.node_table(), np.ascontiguousarray(src, dtype=float)

    def wrench(self, position, rotation, currents) -> np.ndarray:
        """Magnetic wrench (Fx, Fy, Fz, Mx, My, Mz) on the model, rig frame, moment about its CoM; no gravity."""
        g, w0 = self.wrench_parts(position, rotation)
        return g @ np.asarray(currents, float) + w0

    def wrench_pose6(self, pose6, currents) -> np.ndarray:
        p = np.asarray(pose6, float)
        return self.wrench(p[:3], rotation_from_pose6(p), currents)

    def weight(self) -> np.ndarray:
        """Gravity's wrench on the model (rig frame, about the CoM)."""
        return np.array([0.0, 0.0, -self.mass * self.gravity, 0.0, 0.0, 0.0])

    def field(self, points, currents=None) -> np.ndarray:
        """B (P, 3) in tesla at rig-frame points (P, 3) from the coils (currents in A) and the fixed magnets."""
        i = np.zeros(self.n_coils) if currents is None else np.asarray(currents, float)
        amps = np.concatenate([self.coil_loops.currents * i, self.sources.currents[self.n_coils:]])
        s = self.sources
        return loop_field(np.atleast_2d(points), s.centers, s.axes, s.radii, amps)

    # -- equilibrium and linearisation --------------------------------------------------------------------------
    def _perturbed(self, position, rotation, j: int, h: float):
        if j < 3:
            p = np.array(position, float)
            p[j] += h
            return p, rotation
        rv = np.zeros(3)
        rv[j - 3] = h
        return position, Rotation.from_rotvec(rv).as_matrix() @ rotation

    def pose_jacobian(self, position, rotation, currents=None, step: float = 2e-4) -> np.ndarray:
        """d wrench / d pose (6 x 6; columns x, y, z, rotation about rig x, y, z), central differences with
        one Richardson refinement (error ~ step^4 * w^(5)), SI."""
        i = np.zeros(self.n_coils) if currents is None else np.asarray(currents, float)
        jac = np.zeros((6, 6))
        for j in range(6):
            h = step if j < 3 else step * 10.0
            d = []
            for hh in (h, h / 2):
                wp = self.wrench(*self._perturbed(position, rotation, j, hh), i)
                wm = self.wrench(*self._perturbed(position, rotation, j, -hh), i)
                d.append((wp - wm) / (2 * hh))
            jac[:, j] = (4 * d[1] - d[0]) / 3
        return jac

    def solve_equilibrium(self, start=None, tol: float = 1e-12, max_iter: int = 50) -> np.ndarray:
        """The zero-current pose where the magnets hold the weight: pose6 (m, rad).

        Newton's method on the 6 wrench components with the numerical stiffness; the minimum-norm step keeps
        a neutral direction (yaw in an axisymmetric field) where it started.
        """
        position = np.asarray(self.spec.equilibrium_guess if start is None else start[:3], float).copy()
        rotation = np.eye(3) if start is None or len(start) < 6 else rotation_from_pose6(start)
        weight = self.mass * self.gravity
        for _ in range(max_iter):
            r = self.wrench(position, rotation, np.zeros(self.n_coils)) + self.weight()
            scale = np.array([weight] * 3 + [weight * 0.05] * 3)
            if np.all(np.abs(r) <= tol * scale):
                return pose6_from(position, rotation)
            step = np.linalg.lstsq(self.pose_jacobian(position, rotation), -r, rcond=1e-9)[0]
            step[:3] = np.clip(step[:3], -0.005, 0.005)
            step[3:] = np.clip(step[3:], -0.05, 0.05)
            position = position + step[:3]
            rotation = Rotation.from_rotvec(step[3:]).as_matrix() @ rotation
        residual = self.wrench(position, rotation, np.zeros(self.n_coils)) + self.weight()
        msg = (f'{self.spec.path}: no weight equilibrium found near {self.spec.equilibrium_guess.tolist()} m '
               f'(residual wrench {np.round(residual, 6).tolist()} after {max_iter} Newton steps)')
        raise EquilibriumError(msg)

    @property
    def equilibrium(self) -> np.ndarray:
        """The operating pose6 (computed once): the zero-current weight equilibrium of a rig with permanent
        magnets; for a rig of coils alone, ``equilibrium_guess`` level, held by :attr:`bias_currents`."""
        if self._equilibrium is None:
            if self.magnet_loops is None:
                self._equilibrium = np.array([*np.asarray(self.spec.equilibrium_guess, float), 0.0, 0.0, 0.0])
            else:
                self._equilibrium = self.solve_equilibrium()
        return self._equilibrium.copy()

    @property
    def bias_currents(self) -> np.ndarray:
        """(n_coils,) A held at the operating point: zeros with permanent magnets (they carry the weight), else the
        minimum-norm currents whose wrench cancels the weight at :attr:`equilibrium` (EquilibriumError if none can).
        """
        if self._bias is None:
            if self.magnet_loops is not None:
                self._bias = np.zeros(self.n_coils)
            else:
                p = self.equilibrium
                g, w0 = self.wrench_parts(p[:3], rotation_from_pose6(p))
                need = -(w0 + self.weight())
                bias = np.linalg.lstsq(g, need, rcond=None)[0]
                residual = g @ bias - need
                if np.abs(residual).max() > 1e-9 * self.mass * self.gravity:
                    msg = (f'{self.spec.path}: the coils cannot hold the weight at '
                           f'{self.spec.equilibrium_guess.tolist()} m (residual wrench {np.round(residual, 6).tolist()}'
                           ' N, N m); expected coils that lift the model there, or permanent magnets')
                    raise EquilibriumError(msg)
                self._bias = bias
        return self._bias.copy()

    def derivative_table(self, pose6=None) -> DerivativeTable:
        """The derivative table of this rig: d wrench / d (pose, currents) at ``pose6`` (default: the equilibrium).

        Rows x, y, z, rotations about rig x, y, z, then one per coil; columns Fx..Mz; SI, and for 8 coils also
        Table 3's units and frame (``paper``; None otherwise).
        """
        p = self.equilibrium if pose6 is None else np.asarray(pose6, float)
        position, rotation = p[:3], rotation_from_pose6(p)
        jac = self.pose_jacobian(position, rotation, self.bias_currents if self.magnet_loops is None else None)
        g, _ = self.wrench_parts(position, rotation)
        si = np.vstack([jac.T, g.T])
        return DerivativeTable(paper=units.si_table_to_paper(si) if self.n_coils == 8 else None, si=si)

    def state_space(self, table: DerivativeTable | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Continuous linear model about the equilibrium: x' = A x + B u.

        State (12): position deviation (3, m), small rotation (3, rad), velocity (3, m/s), angular velocity
        (3, rad/s, rig axes); input: the coil currents (A).  A (12, 12), B (12, n_coils).
        """
        t = self.derivative_table() if table is None else table
        inv_m = np.diag(np.concatenate([np.full(3, 1.0 / self.mass), 1.0 / np.diag(self.inertia)]))
        a = np.zeros((12, 12))
        a[:6, 6:] = np.eye(6)
        a[6:, :6] = inv_m @ t.stiffness
        b = np.zeros((12, self.n_coils))
        b[6:, :] = inv_m @ t.current_gain
        return a, b


def load_rig(path: Path | str | None = None, n_quad: int | None = None) -> Rig:
    """Load a rig file (default: the shipped, identified paper rig ``config/paper_rig.yaml``)."""
    return Rig(load_rig_spec(default_rig_file() if path is None else path), n_quad=n_quad)
