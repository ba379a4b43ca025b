"""The plant: the suspended model as a 6-DOF rigid body (paper Eqs. 1-2) in a finite test section.

State (SI, REP 103): t (s); CoM position p (3,) m, rig frame; attitude quaternion q (4,) [x, y, z, w] (body ->
rig); velocity v (3,) m/s, rig frame; angular velocity w (3,) rad/s, body frame.  Fixed-step RK4 with currents
and external wrench held over a control period; a touchdown on a wall, the floor or the ceiling is reported as
an :class:`Event`.  Equations, integration and the touchdown rule: ``docs/plant.md``.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from msbs_core import units
from msbs_core.components import rotation
from msbs_core.components.command_queue import CommandQueue
from msbs_core.components.force_models import ForceModel
from msbs_core.components.rk4_code import SCALAR, ScalarDialect, compile_rk4, rk4_source
from msbs_core.errors import InputError
from msbs_core.kernel import compiled
from msbs_core.kernel.plant_step import CompiledStep, compiles_coil_model

#: surface names per (axis, side): side 0 = the negative bound, 1 = the positive bound
SURFACES = (('upstream_wall', 'downstream_wall'), ('right_wall', 'left_wall'), ('floor', 'ceiling'))


@dataclass(frozen=True)
class Event:
    """A touchdown: the model reached ``surface`` at time ``t`` (s), centre of mass at ``position`` (m)."""

    t: float
    surface: str
    position: tuple[float, float, float]


@dataclass(frozen=True)
class PlantState:
    """A snapshot of the plant state (see the module docstring for frames and units)."""

    t: float
    position: np.ndarray
    quaternion: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray


def check_finite(values: np.ndarray, name: str, shape: tuple[int, ...]) -> np.ndarray:
    """Return ``values`` as a float array of ``shape``; InputError naming ``name`` if not finite or wrong shape."""
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f'{name}: expected {shape} numbers, got {values!r}') from None
    if arr.shape != shape:
        raise InputError(f'{name}: expected shape {shape}, got {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise InputError(f'{name}: every value must be finite, got {arr.tolist()}')
    return arr


class Plant:
    """6-DOF rigid body with a pluggable force model (``docs/plant.md``).

    Args:
        force_model: :class:`~msbs_core.components.force_models.ForceModel` (magnetic wrench, rig frame).
        mass: kg.  inertia: 3x3 kg m^2, body frame about the CoM.
        gravity: m/s^2 (default standard gravity).
        substeps: RK4 steps per control period (>= 1).
        bounds: 3x2 [[x_min, x_max], [y_min, y_max], [z_min, z_max]] of the test section, rig frame, m.
        body_radius, body_length: the model cylinder (m), axis along body x.
        equilibrium: (6,) pose used by :meth:`reset` when no pose is given.
        engine: 'kernel' (default: the compiled per-period RK4, :mod:`msbs_core.kernel`, for the linear model
            and the coil model of a rig) or 'python' (the generated Python RK4, the reference).
        warm_up: load the compiled RK4 at construction (default), not at the first step.
    """

    def __init__(self, force_model: ForceModel, mass: float, inertia: np.ndarray, *, gravity: float = units.G0,
                 substeps: int = 2, bounds: np.ndarray | None = None, body_radius: float = 0.0,
                 body_length: float = 0.0, equilibrium: np.ndarray | None = None, engine: str = 'kernel',
                 warm_up: bool = True) -> None:
        if substeps < 1:
            raise InputError(f'plant substeps: expected an integer >= 1, got {substeps}')
        self.force_model = force_model
        self.mass = float(mass)
        self.inertia = np.array(inertia, dtype=float).reshape(3, 3)
        self.gravity = float(gravity)
        self.substeps = int(substeps)
        self.bounds = None if bounds is None else np.array(bounds, dtype=float).reshape(3, 2)
        self.body_radius = float(body_radius)
        self.body_length = float(body_length)
        self.equilibrium = np.zeros(6) if equilibrium is None else np.array(equilibrium, dtype=float).reshape(6)
        #: inline the force model into the generated RK4 code (the linear model) or call its stage function
        self.inline_force = hasattr(force_model, 'inline_source') and hasattr(force_model, 'constant_wrench')
        self.weight = self.mass * self.gravity  #: N
        self._rk4 = self.integrator(SCALAR)
        compilable = self.inline_force or compiles_coil_model(force_model)
        self.engine = compiled.resolve(engine) if compilable else 'python'
        self._compiled = CompiledStep(self, warm_up) if self.engine == 'kernel' else None
        reach = math.hypot(0.5 * self.body_length, self.body_radius)
        #: (x_min, x_max, y_min, y_max, z_min, z_max) m: while the CoM is inside this box, with the cylinder in a
        #: sphere of radius sqrt((L/2)^2 + r^2) about it, no surface can be touched
        self.clear_box = (() if self.bounds is None else
                          tuple(float(b + sgn * reach) for row in self.bounds for b, sgn in zip(row, (1.0, -1.0))))
        self._queue = CommandQueue('external wrench')
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, pose: np.ndarray | None = None, velocity: np.ndarray | None = None,
              angular_velocity: np.ndarray | None = None, t: float = 0.0) -> None:
        """Put the model at ``pose`` (6,) [x, y, z, roll, pitch, yaw] (default: the equilibrium) at rest."""
        pose = self.equilibrium if pose is None else check_finite(pose, 'plant reset pose', (6,))
        v = np.zeros(3) if velocity is None else check_finite(velocity, 'plant reset velocity', (3,))
        w = np.zeros(3) if angular_velocity is None else check_finite(angular_velocity, 'plant reset omega', (3,))
        q = rotation.quat_from_rpy(*pose[3:])
        self._x = (*(float(c) for c in pose[:3]), *(float(c) for c in q), *(float(c) for c in v),
                   *(float(c) for c in w))
        self._t0 = float(t)
        self._k = 0
        self._dt = None
        self._t = float(t)
        self._ext = (0.0,) * 6
        self._queue.clear()
        self._contact: frozenset[str] = frozenset()

    def set_state(self, position: np.ndarray, quaternion: np.ndarray, velocity: np.ndarray,
                  angular_velocity: np.ndarray) -> None:
        """Overwrite the state (tests, replays); the quaternion is normalised."""
        p = check_finite(position, 'position', (3,))
        q = check_finite(quaternion, 'quaternion', (4,))
        q = q / np.linalg.norm(q)
        v = check_finite(velocity, 'velocity', (3,))
        w = check_finite(angular_velocity, 'angular_velocity', (3,))
        self._x = tuple(float(c) for c in np.concatenate([p, q, v, w]))

    @property
    def t(self) -> float:
        return self._t

    @property
    def state(self) -> PlantState:
        x = self._x
        return PlantState(self._t, np.array(x[0:3]), np.array(x[3:7]), np.array(x[7:10]), np.array(x[10:13]))

    def state_vector(self) -> np.ndarray:
        """(13,) [p, q, v, w] as one array."""
        return np.array(self._x)

    def state_tuple(self) -> tuple[float, ...]:
        """(13,) [p, q, v, w] as a tuple of floats (hot loop; frames and units of the module docstring)."""
        return self._x

    def pose6(self) -> np.ndarray:
        """(6,) [x, y, z, roll, pitch, yaw] (m, rad)."""
        x = self._x
        return np.array((x[0], x[1], x[2], *rotation.rpy_from_quat_s(x[3], x[4], x[5], x[6])))

    def pose_tuple(self) -> tuple[float, ...]:
        """Same as :meth:`pose6` as a tuple of floats (hot loop)."""
        x = self._x
        return (x[0], x[1], x[2], *rotation.rpy_from_quat_s(x[3], x[4], x[5], x[6]))

    # ------------------------------------------------------------------ inputs
    def set_external_wrench(self, wrench: np.ndarray, effective_time: float = 0.0) -> None:
        """External wrench (6,) [F (N), M about the CoM (N m)], rig frame, effective from ``effective_time`` (s):
        applied by the first step starting at or after it (within 1e-9 s); of equal times the later one wins."""
        w = check_finite(wrench, 'external wrench', (6,))
        self._queue.push(tuple(float(c) for c in w), effective_time)

    def external_wrench_at(self, t: float) -> tuple[float, ...]:
        """Apply the external-wrench commands due at step time t (s); returns the held wrench (6,)."""
        w = self._queue.pop_due(t)
        if w is not None:
            self._ext = w
        return self._ext

    @property
    def external_wrench(self) -> tuple[float, ...]:
        """The held external wrench (6,) N, N m, rig frame."""
        return self._ext

    # ------------------------------------------------------------------ dynamics
    def derivative_reference(self, x: np.ndarray, currents: np.ndarray, external_wrench: np.ndarray) -> np.ndarray:
        """d/dt of the 13-state ``x`` written with numpy from the equations above (the generated RK4 code's
        reference in the tests; not used in the hot loop)."""
        x = np.asarray(x, dtype=float)
        p, q, v, w = x[0:3], x[3:7], x[7:10], x[10:13]
        wrench = self.force_model.wrench(p, q, currents) + np.asarray(external_wrench, dtype=float)
        R = rotation.quat_to_matrix(q)
        acc = wrench[:3] / self.mass - np.array([0.0, 0.0, self.gravity])
        m_body = R.T @ wrench[3:]
        wdot = np.linalg.solve(self.inertia, m_body - np.cross(w, self.inertia @ w))
        qdot = 0.5 * rotation.quat_multiply(q, np.array([w[0], w[1], w[2], 0.0]))
        return np.concatenate([v, qdot, acc, wdot])

    def step(self, dt: float, currents: np.ndarray, external_wrench: np.ndarray | None = None) -> list[Event]:
        """Integrate from t to t + dt with ``currents`` (n_coils,) A held; returns the touchdown events of this step.

        ``external_wrench`` (6,), if given, replaces the held external wrench from now on (same as
        ``set_external_wrench(w, effective_time=t)``); queued time-stamped commands due at t apply first.
        """
        t = self._t
        e = self.external_wrench_at(t)
        if external_wrench is not None:
            e = self._ext = tuple(float(c) for c in check_finite(external_wrench, 'external wrench', (6,)))
        if self.inline_force:
            c = self.force_model.constant_wrench(currents).tolist()
            stage = None
        else:
            c = [0.0] * 6
            stage = self.force_model.prepare(currents)
        if self._compiled is not None:
            self._x = self._compiled(self._x, dt, self.period_constants(c, e), currents)
        else:
            self._x = self._rk4(self._x, dt / self.substeps, self.substeps, self.period_constants(c, e), stage)
        if self._dt != dt:
            self._t0, self._k, self._dt = t, 0, dt
        self._k += 1
        self._t = self._t0 + self._k * dt
        if self.bounds is None:
            return []
        self._x, self._contact, events = self.check_bounds(self._x, self._contact, self._t)
        return events

    def period_constants(self, c, e) -> tuple:
        """The RK4 code's c0..c5: the force model's constant wrench c (6,) plus the external wrench e (6,) minus the
        weight on z; floats or (N,) arrays per component alike."""
        return (c[0] + e[0], c[1] + e[1], c[2] + e[2] - self.weight, c[3] + e[3], c[4] + e[4], c[5] + e[5])

    def rk4_source(self, d: ScalarDialect = SCALAR) -> str:
        """The generated RK4 code for this force model and inertia in dialect ``d`` (``rk4_code.rk4_source``)."""
        if self.inline_force:
            force = self.force_model.inline_source(d)
        else:
            force = ['fx, fy, fz, mx, my, mz = stage(px, py, pz, qx, qy, qz, qw)',
                     'fx += c0', 'fy += c1', 'fz += c2', 'mx += c3', 'my += c4', 'mz += c5']
        return rk4_source(d, force, self.inertia, self.mass)

    def integrator(self, d: ScalarDialect = SCALAR) -> Callable:
        """``rk4(x, h, n, c, stage) -> x`` compiled from :meth:`rk4_source` (``rk4_code.rk4_source``)."""
        return compile_rk4(d, self.rk4_source(d), f'Plant rk4, {type(d).__name__}')

    def check_bounds(self, x: tuple[float, ...], contact: frozenset[str], t: float
                     ) -> tuple[tuple[float, ...], frozenset[str], list[Event]]:
        """The touchdown rule (``docs/plant.md``) on state x (13,) at time t (s), given the surfaces in
        ``contact`` before: (state put back on the surfaces it reached, surfaces in contact, new events)."""
        if not contact:
            inner = self.clear_box
            if (inner[0] < x[0] < inner[1] and inner[2] < x[1] < inner[3] and inner[4] < x[2] < inner[5]):
                return x, contact, []
        qx, qy, qz, qw = x[3:7]
        axis = (1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy + qz * qw), 2.0 * (qx * qz - qy * qw))
        events: list[Event] = []
        in_contact: set[str] = set()
        p = list(x[0:3])
        v = list(x[7:10])
        touched = False
        for j in range(3):
            a = abs(axis[j])
            extent = 0.5 * self.body_length * a + self.body_radius * math.sqrt(max(0.0, 1.0 - a * a))
            lo, hi = self.bounds[j]
            for side, crossed, limit in ((0, p[j] - extent <= lo, lo + extent), (1, p[j] + extent >= hi, hi - extent)):
                if not crossed:
                    continue
                name = SURFACES[j][side]
                in_contact.add(name)
                touched = True
                p[j] = limit
                if (side == 0 and v[j] < 0.0) or (side == 1 and v[j] > 0.0):
                    v[j] = 0.0
                if name not in contact:
                    events.append(Event(t, name, (float(p[0]), float(p[1]), float(p[2]))))
        if touched:
            x = (*p, *x[3:7], *v, 0.0, 0.0, 0.0)
        return x, frozenset(in_contact), events
