"""The plant: the suspended model as a 6-DOF rigid body (paper Eqs. 1-2) in a finite test section.

State (SI, REP 103): time t (s); position p (3,) of the centre of mass in the rig frame (m); attitude quaternion
q (4,) [x, y, z, w] (body -> rig); velocity v (3,) in the rig frame (m/s); angular velocity w (3,) in the body
frame (rad/s).

Equations, with the magnetic wrench (F_m, M_m) from the force model and the external wrench (F_e, M_e), all in
the rig frame and about the centre of mass:

    m dv/dt = F_m + F_e + m g_vec                       (g_vec = [0, 0, -g])
    I dw/dt + w x (I w) = R^T (M_m + M_e)               (Euler's equation, body frame: Eq. 1's second line)
    dq/dt = 1/2 q (x) [w, 0],   dp/dt = v

The translational line is Eq. 1's first line (m dV/dt + w x mV = sum F, body frame) written in the inertial rig
frame, where the w x mV term is absorbed by differentiating in a non-rotating frame; the rotation R of Eq. 2
appears in the moment line.  Integration: fixed-step classical RK4 with ``substeps`` steps per control period,
currents and external wrench held over the period (the amplifier is a zero-order hold); the quaternion is
renormalised after every sub-step.

The test section is a box (rig frame) and the model a cylinder of given radius and length along body x; when the
cylinder's bounding box reaches a wall, the floor or the ceiling, :meth:`Plant.step` reports an :class:`Event`,
puts the model back on the surface, removes the velocity into the surface and the angular velocity (the plant
is not a contact simulator: a run with a touchdown has failed, and the simulation stops at the first one by
default).  The state therefore never becomes NaN or leaves the section.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from msbs_core import units
from msbs_core.components import rotation
from msbs_core.components.force_models import ForceModel
from msbs_core.errors import InputError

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
    """6-DOF rigid body with a pluggable force model (see the module docstring).

    Args:
        force_model: :class:`~msbs_core.components.force_models.ForceModel` (magnetic wrench, rig frame).
        mass: kg.  inertia: 3x3 kg m^2, body frame about the CoM.
        gravity: m/s^2 (default standard gravity).
        substeps: RK4 steps per control period (>= 1).
        bounds: 3x2 [[x_min, x_max], [y_min, y_max], [z_min, z_max]] of the test section, rig frame, m.
        body_radius, body_length: the model cylinder (m), axis along body x.
        equilibrium: (6,) pose used by :meth:`reset` when no pose is given.
    """

    def __init__(self, force_model: ForceModel, mass: float, inertia: np.ndarray, *, gravity: float = units.G0,
                 substeps: int = 2, bounds: np.ndarray | None = None, body_radius: float = 0.0,
                 body_length: float = 0.0, equilibrium: np.ndarray | None = None) -> None:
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
        self._rk4 = self._build_rk4()
        reach = math.hypot(0.5 * self.body_length, self.body_radius)
        self._inner = (() if self.bounds is None else
                       tuple(float(b + sgn * reach) for row in self.bounds for b, sgn in zip(row, (1.0, -1.0))))
        self._pending: list[tuple[float, int, tuple[float, ...]]] = []
        self._seq = 0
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
        self._pending.clear()
        self._contact: set[str] = set()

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
        """External wrench (6,) [F (N), M about the CoM (N m)], rig frame, effective from ``effective_time`` (s).

        Commands take effect at the first step whose start time is >= effective_time (within 1e-9 s); for equal
        effective times the one given later wins.
        """
        w = check_finite(wrench, 'external wrench', (6,))
        if not math.isfinite(effective_time):
            raise InputError(f'external wrench effective_time: expected a finite time, got {effective_time}')
        self._pending.append((float(effective_time), self._seq, tuple(float(c) for c in w)))
        self._seq += 1
        self._pending.sort()

    @property
    def external_wrench(self) -> np.ndarray:
        return np.array(self._ext)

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
        """Integrate from t to t + dt with ``currents`` (8,) A held; returns the touchdown events of this step.

        ``external_wrench`` (6,), if given, replaces the held external wrench from now on (same as
        ``set_external_wrench(w, effective_time=t)``); queued time-stamped commands due at t apply first.
        """
        t = self._t
        pending = self._pending
        while pending and pending[0][0] <= t + 1e-9:
            self._ext = pending.pop(0)[2]
        if external_wrench is not None:
            self._ext = tuple(float(c) for c in check_finite(external_wrench, 'external wrench', (6,)))
        e = self._ext
        if self._inline:
            c = self.force_model.constant_wrench(currents).tolist()
            stage = None
        else:
            c = [0.0] * 6
            stage = self.force_model.prepare(currents)
        consts = (c[0] + e[0], c[1] + e[1], c[2] + e[2] - self._weight, c[3] + e[3], c[4] + e[4], c[5] + e[5])
        self._x = self._rk4(self._x, dt / self.substeps, self.substeps, consts, stage)
        if self._dt != dt:
            self._t0, self._k, self._dt = t, 0, dt
        self._k += 1
        self._t = self._t0 + self._k * dt
        if self.bounds is None:
            return []
        return self._check_bounds()

    def _build_rk4(self):
        """Generate the RK4 integrator as straight-line Python for this force model and inertia.

        CPython spends most of a small-vector numpy call on overhead, and a generic tuple/zip RK4 on building
        tuples; written-out scalar code with the constants inlined runs several times faster, which is what
        makes the in-process simulation faster than real time by a wide margin.  The arithmetic is exactly the
        equations of the module docstring; ``derivative_reference`` is the test oracle.
        """
        inline = hasattr(self.force_model, 'inline_source') and hasattr(self.force_model, 'constant_wrench')
        self._inline = inline
        self._weight = self.mass * self.gravity
        i00, i01, i02, i10, i11, i12, i20, i21, i22 = (repr(float(v)) for v in self.inertia.ravel())
        j00, j01, j02, j10, j11, j12, j20, j21, j22 = (repr(float(v)) for v in np.linalg.inv(self.inertia).ravel())
        inv_m = repr(1.0 / self.mass)
        body = []
        if inline:
            body += self.force_model.inline_source()
        else:
            body += ['fx, fy, fz, mx, my, mz = stage(px, py, pz, qx, qy, qz, qw)',
                     'fx += c0', 'fy += c1', 'fz += c2', 'mx += c3', 'my += c4', 'mz += c5']
        body += [
            # body-frame moment R^T M: rotate by the conjugate quaternion u = -q_vec: t = 2 u x M, M' = M + w t + u x t
            'tx = 2.0*(qz*my - qy*mz)', 'ty = 2.0*(qx*mz - qz*mx)', 'tz = 2.0*(qy*mx - qx*my)',
            'bx = mx + qw*tx + (qz*ty - qy*tz)', 'by = my + qw*ty + (qx*tz - qz*tx)',
            'bz = mz + qw*tz + (qy*tx - qx*ty)',
        ]
        diagonal = not np.any(self.inertia - np.diag(np.diag(self.inertia)))
        if diagonal:
            body += [f'hx = {i00}*wx', f'hy = {i11}*wy', f'hz = {i22}*wz',
                     'rx = bx - (wy*hz - wz*hy)', 'ry = by - (wz*hx - wx*hz)', 'rz = bz - (wx*hy - wy*hx)',
                     f'dwx = {j00}*rx', f'dwy = {j11}*ry', f'dwz = {j22}*rz']
        else:
            body += [f'hx = {i00}*wx + {i01}*wy + {i02}*wz', f'hy = {i10}*wx + {i11}*wy + {i12}*wz',
                     f'hz = {i20}*wx + {i21}*wy + {i22}*wz',
                     'rx = bx - (wy*hz - wz*hy)', 'ry = by - (wz*hx - wx*hz)', 'rz = bz - (wx*hy - wy*hx)',
                     f'dwx = {j00}*rx + {j01}*ry + {j02}*rz', f'dwy = {j10}*rx + {j11}*ry + {j12}*rz',
                     f'dwz = {j20}*rx + {j21}*ry + {j22}*rz']
        body += [('return (vx, vy, vz, 0.5*(qw*wx + qy*wz - qz*wy), 0.5*(qw*wy - qx*wz + qz*wx), '
                  '0.5*(qw*wz + qx*wy - qy*wx), -0.5*(qx*wx + qy*wy + qz*wz), '
                  f'fx*{inv_m}, fy*{inv_m}, fz*{inv_m}, dwx, dwy, dwz)')]
        state = ['px', 'py', 'pz', 'qx', 'qy', 'qz', 'qw', 'vx', 'vy', 'vz', 'wx', 'wy', 'wz']
        k = [[f'k{s}_{n}' for n in range(13)] for s in range(4)]
        # the four stages are written out inline (no call per stage: a Python call with 13 arguments and a
        # 13-tuple back costs about as much as the arithmetic); stage s reads its inputs from names _i_<state>
        # (stage 0: the state itself) and assigns its derivative to k<s>_0..12
        *lines, ret = body
        assert ret.startswith('return (') and ret.endswith(')')
        deriv = ret[len('return ('):-1]
        parts, depth, start = [], 0, 0  # the 13 comma-separated derivative expressions (top level)
        for pos, ch in enumerate(deriv):
            depth += (ch == '(') - (ch == ')')
            if ch == ',' and depth == 0:
                parts.append(deriv[start:pos].strip())
                start = pos + 1
        parts.append(deriv[start:].strip())

        def stage(s: int) -> list[str]:
            if s == 0:
                rename = {}
            else:
                rename = {v: f'_i_{v}' for v in state}
            words = re.compile(r'\b(' + '|'.join(state) + r')\b')

            def sub(line: str) -> str:
                return words.sub(lambda m: rename.get(m.group(1), m.group(1)), line) if rename else line
            out = []
            if s:  # one statement per name: a 13-name tuple assignment builds and unpacks a tuple
                factor = 'h' if s == 3 else 'hh'
                out += [f'{rename[v]} = {v} + {factor}*{kk}' for v, kk in zip(state, k[s - 1])]
            out += [sub(line) for line in lines]
            out += [f'{kk} = {sub(e)}' for kk, e in zip(k[s], parts, strict=True)]
            return out

        src = ['def rk4(x, h, n, c, stage):',
               '    c0, c1, c2, c3, c4, c5 = c',
               f'    {", ".join(state)} = x',
               '    hh = 0.5*h', '    h6 = h/6.0',
               '    for _ in range(n):']
        for s_ in range(4):
            src += ['        ' + line for line in stage(s_)]
        for n, v in enumerate(state):
            src.append(f'        {v} = {v} + h6*({k[0][n]} + 2.0*({k[1][n]} + {k[2][n]}) + {k[3][n]})')
        src += ['        _n = 1.0/sqrt(qx*qx + qy*qy + qz*qz + qw*qw)',
                '        qx = qx*_n', '        qy = qy*_n', '        qz = qz*_n', '        qw = qw*_n',
                f'    return ({", ".join(state)})']
        namespace: dict = {'sqrt': math.sqrt, 'atan2': math.atan2}
        exec(compile('\n'.join(src), '<Plant rk4>', 'exec'), namespace)  # noqa: S102
        self._rk4_source = '\n'.join(src)
        return namespace['rk4']

    def _check_bounds(self) -> list[Event]:
        x = self._x
        if not self._contact:
            # cheap test first: the cylinder fits in a sphere of radius sqrt((L/2)^2 + r^2) about its CoM
            inner = self._inner
            if (inner[0] < x[0] < inner[1] and inner[2] < x[1] < inner[3] and inner[4] < x[2] < inner[5]):
                return []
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
                if name not in self._contact:
                    events.append(Event(self._t, name, (float(p[0]), float(p[1]), float(p[2]))))
        self._contact = in_contact
        if touched:
            self._x = (*p, *x[3:7], *v, 0.0, 0.0, 0.0)
        return events
