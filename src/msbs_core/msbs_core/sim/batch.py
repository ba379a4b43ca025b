"""Vectorised batch simulation: N seeds of the linear force model in lock-step, for design studies.

:class:`BatchSimulation` runs the closed loop of :class:`msbs_core.sim.simulation.Simulation` for N seeds at
once, every per-seed quantity held as a numpy array with the seeds along the first axis, so the Python overhead
of a control period is paid once for the whole batch instead of once per seed.  The per-period order and the
arithmetic are those of the scalar loop (see :mod:`msbs_core.sim.simulation`), operation for operation:

  1. true pose (N, 6) from the plant state (quaternion -> roll-pitch-yaw)
  2. sensor: noise from each seed's own generator (``component_seeds(seed)['sensor']``, drawn in the same
     blocks as :class:`~msbs_core.components.sensor.LaserSensor`), quantisation, quaternion encoding, latency buffer
  3. PD controller: setpoint commands, decode, filtered derivative, PD law + stiffness feed-forward,
     minimum-norm allocation with uniform scaling at the current limit, Eq. 13 per-sample estimate
  4. amplifiers: transport delay, current clip, first-order lag
  5. plant: external-wrench commands, the plant's own generated RK4 code (quaternion attitude, the configured
     sub-steps) evaluated on arrays, then the touchdown check

Sample instants, setpoint and external-wrench commands are the same for every seed, so they are decided once.
Exactness: numpy's element-wise +, -, *, / and sqrt round exactly like Python floats, and the coil-current
matrix product is evaluated per seed by the same matrix-vector routine; numpy's vectorised ``arctan2`` and
``arcsin`` differ from the C library's in the last bit on AVX-512 machines, so those go through
:func:`math.atan2` / :func:`math.asin` element by element.  The result: seed k of a batch reproduces
``Simulation(config, seed=k).run(schedule)`` bit for bit (tested; the contract is 1e-9 m / rad).

Touchdowns: the vectorised test is the plant's inner-sphere test; a seed that fails it (or is in contact) is
handed to the scalar :class:`~msbs_core.components.plant.Plant`'s own bounds code.  With ``plant.stop_on_touchdown``
a seed's trajectory ends at its first touchdown (``BatchTrajectory.length``; later samples are NaN) while the
other seeds run on.

Not vectorised: the ``coil`` force model (the coil model is evaluated per pose; use ``Simulation`` per seed):
:class:`BatchSimulation` raises InputError for it.  Like :class:`Simulation`, the batch runs the built-in PD
loops; controller plugins (``msbs.controllers``, e.g. ``lqr``) are not offered here.
"""
from __future__ import annotations

import math
import re
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from msbs_core.components.plant import Event
from msbs_core.components.sensor import _BLOCK
from msbs_core.control.pd import encode_pose
from msbs_core.errors import InputError
from msbs_core.sim import experiments
from msbs_core.sim.run_config import RunConfig, load_run_config
from msbs_core.sim.simulation import Schedule, Simulation, Trajectory, component_seeds

_atan2, _asin = math.atan2, math.asin


def _vatan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """math.atan2 element-wise (bit-equal to the scalar loop, unlike numpy's SIMD arctan2)."""
    return np.fromiter(map(_atan2, y.tolist(), x.tolist()), float, y.size)


def _vasin(x: np.ndarray) -> np.ndarray:
    return np.fromiter(map(_asin, x.tolist()), float, x.size)


def _rpy(qx: np.ndarray, qy: np.ndarray, qz: np.ndarray, qw: np.ndarray) -> tuple[np.ndarray, ...]:
    """rotation.rpy_from_quat_s on arrays, the same operations."""
    roll = _vatan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    sp = 2.0 * (qw * qy - qz * qx)
    pitch = _vasin(np.minimum(np.maximum(sp, -1.0), 1.0))
    yaw = _vatan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return roll, pitch, yaw


def _quat(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> tuple[np.ndarray, ...]:
    """sensor._quat_from_rpy_s on arrays, the same operations."""
    cr, sr = np.cos(0.5 * roll), np.sin(0.5 * roll)
    cp, sp = np.cos(0.5 * pitch), np.sin(0.5 * pitch)
    cy, sy = np.cos(0.5 * yaw), np.sin(0.5 * yaw)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


_IF = re.compile(r'^(\s*)if (.+):$')
_ASSIGN = re.compile(r'^(\s*)(\w+(?:, \w+)*) = (.+)$')
_TERNARY = re.compile(r'^(\s*)(\w+) = (.+) if (.+) else (.+)$')


def vectorise_rk4_source(src: str) -> str:
    """The plant's generated scalar RK4 source rewritten for arrays: its only two branch forms (``if c:`` over
    one tuple assignment, and ``a = x if c else y``) become ``where``; everything else is unchanged.

    Raises InputError if the source has a form this rewriting does not know (the plant code generator changed).
    """
    lines = src.split('\n')
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        m = _IF.match(line)
        if m:
            indent, cond = m.groups()
            body = _ASSIGN.match(lines[i + 1]) if i + 1 < len(lines) else None
            nxt = lines[i + 2] if i + 2 < len(lines) else ''
            if body is None or body.group(1) != indent + '    ' or nxt.startswith(indent + '    '):
                raise InputError('batch simulation: the plant RK4 code has an if-block this module cannot '
                                 f'vectorise: {line.strip()!r}')
            targets = body.group(2).split(', ')
            values = body.group(3).split(', ')
            if len(values) != len(targets):
                raise InputError(f'batch simulation: cannot vectorise {lines[i + 1].strip()!r}')
            out.append(f'{indent}_m = {cond}')
            out.append(f'{indent}{", ".join(targets)} = '
                       + ', '.join(f'where(_m, {v}, {t})' for t, v in zip(targets, values, strict=True)))
            i += 2
            continue
        m = _TERNARY.match(line)
        if m:
            indent, name, a, cond, b = m.groups()
            out.append(f'{indent}{name} = where({cond}, {a}, {b})')
        elif re.search(r'\bif\b|\belse\b', line):
            raise InputError(f'batch simulation: cannot vectorise plant RK4 line {line.strip()!r}')
        else:
            out.append(line)
        i += 1
    return '\n'.join(out)


_LITERAL = re.compile(r'(?:(?<=\()-|(?<== )-)?(?<![\w.])\d+\.\d*(?:e[-+]?\d+)?(?![\w.])'
                      r'|(?<![\w.])\d+e[-+]?\d+(?![\w.])')


def hoist_literals(src: str) -> tuple[str, dict]:
    """Float literals of ``src`` replaced by names bound to 0-d float64 arrays (same values): numpy multiplies
    an array by a 0-d array about 1.5x faster than by a Python float.  Returns (source, namespace entries)."""
    consts: dict[str, np.ndarray] = {}
    names: dict[str, str] = {}

    def sub(m: re.Match) -> str:
        text = m.group(0)
        if text not in names:
            names[text] = f'_k{len(names)}'
            consts[names[text]] = np.array(float(text))
        return names[text]
    out = _LITERAL.sub(sub, src)
    # the step sizes derived from h: keep them 0-d arrays too (a 0-d array times a 0-d array is a numpy scalar)
    out = out.replace('    hh = ', '    hh = _as0d(').replace('    h6 = ', '    h6 = _as0d(')
    out = re.sub(r'(    h[h6] = _as0d\(.*)$', r'\1)', out, flags=re.MULTILINE)
    return out, consts


@dataclass
class BatchTrajectory:
    """The trajectories of N seeds over K control periods (frames and units as :class:`Trajectory`).

    t (K,) s; pose, measured (NaN where no sample), demand, estimate (N, K, 6); commands, currents (N, K, 8) A;
    setpoint, external (K, 6) (the same for every seed); saturated (N, K) bool; events: per seed, its
    touchdowns; length (N,): periods of each seed's trajectory (shorter than K when ``stop_on_touchdown`` ended
    it; the arrays are NaN / False after it); seeds (N,); dt s.
    """

    t: np.ndarray
    pose: np.ndarray
    measured: np.ndarray
    setpoint: np.ndarray
    demand: np.ndarray
    estimate: np.ndarray
    commands: np.ndarray
    currents: np.ndarray
    external: np.ndarray
    saturated: np.ndarray
    events: list[list[Event]]
    length: np.ndarray
    seeds: tuple[int, ...]
    dt: float

    def trajectory(self, n: int) -> Trajectory:
        """Seed index n (position in ``seeds``) as the scalar :class:`Trajectory` (cut to its length)."""
        k = int(self.length[n])
        return Trajectory(self.t[:k].copy(), self.pose[n, :k].copy(), self.measured[n, :k].copy(),
                          self.setpoint[:k].copy(), self.demand[n, :k].copy(), self.estimate[n, :k].copy(),
                          self.commands[n, :k].copy(), self.currents[n, :k].copy(), self.external[:k].copy(),
                          self.saturated[n, :k].copy(), list(self.events[n]), self.dt)

    def step_rmse(self, windows: list[tuple[int, float, float]], measured: bool = False) -> list[dict]:
        """:func:`msbs_core.sim.experiments.step_rmse` for every seed (list in ``seeds`` order)."""
        return [experiments.step_rmse(self.trajectory(n), windows, measured) for n in range(len(self.seeds))]


class BatchSimulation:
    """N seeds of the linear-model closed loop in lock-step (see the module docstring).

    Args:
        config: a :class:`RunConfig` (default: the shipped ``config/sim.yaml``).
        seeds: run seeds (each as ``Simulation(config, seed=...)``); at least one.
        model: 'linear' (the only vectorised force model; 'coil' raises InputError).
        noise: False zeroes the sensor noise and quantisation, as in :class:`Simulation`.
    """

    def __init__(self, config: RunConfig | None = None, seeds: Sequence[int] = (0,), model: str = 'linear',
                 noise: bool = True) -> None:
        if model != 'linear':
            raise InputError(f'batch simulation: model {model!r} is not vectorised (only the linear force model '
                             "is); run Simulation(config, seed, model='coil') per seed instead")
        self.seeds = tuple(int(s) for s in seeds)
        if not self.seeds:
            raise InputError('batch simulation: expected at least one seed, got none')
        self.config = config if config is not None else load_run_config()
        # the scalar simulation of the first seed supplies every component's parameters, the controller design
        # (refused designs raise here as they do there), the setpoint / wrench command queues and the plant's
        # generated RK4 code and bounds check
        self.template = sim = Simulation(self.config, seed=self.seeds[0], model='linear', noise=noise)
        self.dt = sim.dt
        src, consts = hoist_literals(vectorise_rk4_source(sim.plant._rk4_source))
        namespace: dict = {'sqrt': np.sqrt, 'atan2': _vatan2, 'where': np.where, '_as0d': np.asarray, **consts}
        self._rk4_source = src
        exec(compile(self._rk4_source, '<BatchSimulation rk4>', 'exec'), namespace)  # noqa: S102
        self._rk4 = namespace['rk4']

    def run(self, schedule: Schedule, progress: Callable[[float, float], None] | None = None,
            initial_pose: np.ndarray | None = None) -> BatchTrajectory:
        """Run ``schedule`` for every seed; ``progress(t, duration)`` about every simulated second.

        ``initial_pose``: (6,) for every seed or (N, 6) one per seed (default: the equilibrium at rest).
        """
        sim = self.template
        N = len(self.seeds)
        sim.reset()
        plant, sensor, ctrl, amp, alloc = sim.plant, sim.sensor, sim.controller, sim.amplifier, sim.allocator
        # ---- initial plant states (the scalar plant's reset, per seed)
        if initial_pose is None:
            x0 = np.tile(np.array(plant.state_tuple()), (N, 1))
        else:
            poses = np.asarray(initial_pose, dtype=float)
            poses = np.tile(poses, (N, 1)) if poses.shape == (6,) else poses
            if poses.shape != (N, 6):
                raise InputError(f'batch initial_pose: expected shape (6,) or ({N}, 6), got {poses.shape}')
            x0 = np.empty((N, 13))
            for n in range(N):
                plant.reset(poses[n])
                x0[n] = plant.state_tuple()
            plant.reset()
        state = tuple(x0[:, j].copy() for j in range(13))
        # ---- commands (shared by every seed), queued on the template's controller and plant
        for t, pose in schedule.setpoints:
            ctrl.set_setpoint(encode_pose(pose) if len(pose) == 6 else pose, t)
        for t, w in schedule.wrenches:
            plant.set_external_wrench(w, t)
        # ---- sensor
        rngs = [np.random.default_rng(component_seeds(s)['sensor']) for s in self.seeds]
        std = sensor.noise_std
        res = sensor._res
        noise = np.empty((N, _BLOCK, 6))
        noise_i = _BLOCK
        next_sample = 0
        rate = sensor.rate
        delay_samples = sensor.delay_samples
        buf: deque[np.ndarray] = deque()
        # ---- controller
        # Python-float constants as 0-d float64 arrays (same values; numpy combines those with arrays faster)
        kp, kd, M6 = ([np.array(v) for v in vals] for vals in (ctrl._kp, ctrl._kd, ctrl._M))
        td = ctrl.design.tau_d
        td0 = np.array(td)
        eq = ctrl._eq
        eq0 = [np.array(v) for v in eq]
        K_nz = [(j, q, np.array(kk)) for j, q, kk in ctrl._K_nz]
        one = np.array(1.0)
        active = None
        y_last: list[np.ndarray] | None = None
        d_last: list | None = None
        t_last = 0.0
        rows = np.array(alloc._rows)  # (8, 6) pseudo-inverse, row c = coil c
        limit = alloc.limit
        # ---- amplifier
        a_lag, b_lag, lim = np.array(amp.a), np.array(1.0 - amp.a), np.array(amp.limit)
        line: deque[np.ndarray] = deque([np.zeros((N, 8))] * amp.delay_periods)
        i_amp = np.zeros((N, 8))
        # ---- plant
        w0 = plant.force_model._w0
        Bm = plant.force_model.B
        weight = plant._weight
        substeps = plant.substeps
        h = self.dt / substeps
        inner = plant._inner
        bounded = plant.bounds is not None
        contacts: list[set[str]] = [set() for _ in range(N)]
        in_contact = np.zeros(N, dtype=bool)
        events: list[list[Event]] = [[] for _ in range(N)]
        alive = np.ones(N, dtype=bool)
        length = np.zeros(N, dtype=np.int64)
        stop = sim.stop_on_touchdown

        dt = self.dt
        n_per = math.floor(schedule.duration / dt + 1e-9)
        T = np.arange(n_per) * dt  # k * dt, as the scalar loop computes t
        P = np.full((n_per, N, 6), np.nan)
        Y = np.full((n_per, N, 6), np.nan)
        R = np.empty((n_per, 6))
        W = np.full((n_per, N, 6), np.nan)
        E = np.full((n_per, N, 6), np.nan)
        U = np.full((n_per, N, 8), np.nan)
        Ic = np.full((n_per, N, 8), np.nan)
        X = np.empty((n_per, 6))
        S = np.zeros((n_per, N), dtype=bool)
        every = max(1, round(1.0 / dt))
        zeros = np.zeros(N)
        K_used = n_per
        with np.errstate(divide='ignore', invalid='ignore'):  # where() discards the branch not taken
            for k in range(n_per):
                t = k * dt
                # 1. true pose
                px, py, pz, qx, qy, qz, qw = state[:7]
                roll, pitch, yaw = _rpy(qx, qy, qz, qw)
                pose = (px, py, pz, roll, pitch, yaw)
                # 2. sensor
                due = not (t + 1e-9 < next_sample / rate)
                if due:
                    next_sample += 1
                    if noise_i >= _BLOCK:
                        for n, rng in enumerate(rngs):
                            noise[n] = rng.standard_normal((_BLOCK, 6)) * std
                        noise_i = 0
                    e = noise[:, noise_i, :]
                    noise_i += 1
                    m6 = []
                    for j in range(6):
                        v = pose[j] + e[:, j]
                        m6.append(v if res[j] == 0.0 else (np.rint(v / res[j]) + 0.0) * res[j])
                    y7 = np.column_stack([m6[0], m6[1], m6[2], *_quat(m6[3], m6[4], m6[5])])
                    if not buf:
                        buf.extend([y7] * delay_samples)
                    buf.append(y7)
                    y7 = buf.popleft()
                # 3. controller
                pending = ctrl._pending
                while pending and pending[0][0] <= t + 1e-9:
                    ctrl._set_active(pending.pop(0)[2])
                if ctrl._r is not active:
                    active = ctrl._r
                    r, ff = [np.array(v) for v in ctrl._r], [np.array(v) for v in ctrl._ff]
                if due:
                    y = [y7[:, 0], y7[:, 1], y7[:, 2], *_rpy(y7[:, 3], y7[:, 4], y7[:, 5], y7[:, 6])]
                    if y_last is None:
                        d = acc = [zeros] * 6
                    else:
                        hk = t - t_last
                        g = np.array(1.0 / (td + hk))
                        d = [(td0 * dj + (yj - oj)) * g for dj, yj, oj in zip(d_last, y, y_last)]
                        inv_h = np.array(1.0 / hk)
                        acc = [(dj - oj) * inv_h for dj, oj in zip(d, d_last)]
                    y_last, d_last, t_last = y, d, t
                    Y[k] = np.column_stack(y)
                else:
                    y = y_last if y_last is not None else [np.full(N, v) for v in eq]
                    d = d_last if d_last is not None else [zeros] * 6
                    acc = [zeros] * 6
                w = [a * (rj - yj) - b * dj + fj for a, rj, yj, b, dj, fj in zip(kp, r, y, kd, d, ff)]
                cmd = rows[:, 0] * w[0][:, None]
                for j in range(1, 6):
                    cmd = cmd + rows[:, j] * w[j][:, None]
                peak = np.maximum(cmd.max(axis=1), -cmd.min(axis=1))
                sat = peak > limit
                if sat.any():
                    s = np.where(sat, limit / peak, 1.0)
                    cmd = np.where(sat[:, None], cmd * s[:, None], cmd)
                    scale = s
                else:
                    scale = one
                kdy = [zeros] * 6
                for j, q, kk in K_nz:
                    kdy[j] = kdy[j] + kk * (y[q] - eq0[q])
                est = [m * aj - kj - scale * wj for m, aj, kj, wj in zip(M6, acc, kdy, w)]
                # 4. amplifiers
                line.append(cmd)
                u = line.popleft()
                i_amp = a_lag * i_amp + b_lag * np.minimum(np.maximum(u, -lim), lim)
                # record (the scalar loop's order: before the plant step)
                P[k] = np.column_stack(pose)
                R[k] = active
                W[k] = np.column_stack(w)
                E[k] = np.column_stack(est)
                U[k] = cmd
                Ic[k] = i_amp
                S[k] = sat
                # 5. plant
                pend = plant._pending
                while pend and pend[0][0] <= t + 1e-9:
                    plant._ext = pend.pop(0)[2]
                ex = plant._ext
                c = w0 + np.matmul(Bm, i_amp[:, :, None])[:, :, 0]
                consts = (c[:, 0] + ex[0], c[:, 1] + ex[1], c[:, 2] + ex[2] - weight, c[:, 3] + ex[3],
                          c[:, 4] + ex[4], c[:, 5] + ex[5])
                state = self._rk4(state, h, substeps, consts, None)
                X[k] = ex
                length[alive] = k + 1
                if bounded:
                    x0_, x1_, x2_ = state[0], state[1], state[2]
                    check = in_contact | ~((inner[0] < x0_) & (x0_ < inner[1]) & (inner[2] < x1_) & (x1_ < inner[3])
                                           & (inner[4] < x2_) & (x2_ < inner[5]))
                    if check.any():
                        state = self._touchdowns(np.nonzero(check)[0], state, contacts, in_contact, events, alive,
                                                 (k + 1) * dt, stop)
                        if stop and not alive.any():
                            K_used = k + 1
                            break
                if progress is not None and k % every == 0 and k:
                    progress(t, schedule.duration)
        sl = slice(0, K_used)
        for n in range(N):  # a stopped seed's samples after its stop are not part of its trajectory
            if length[n] < K_used:
                for arr in (P, Y, W, E, U, Ic):
                    arr[length[n]:K_used, n] = np.nan
                S[length[n]:K_used, n] = False
        return BatchTrajectory(T[sl], P[sl].transpose(1, 0, 2).copy(), Y[sl].transpose(1, 0, 2).copy(), R[sl],
                               W[sl].transpose(1, 0, 2).copy(), E[sl].transpose(1, 0, 2).copy(),
                               U[sl].transpose(1, 0, 2).copy(), Ic[sl].transpose(1, 0, 2).copy(), X[sl],
                               S[sl].T.copy(), events, length, self.seeds, dt)

    def _touchdowns(self, idx: np.ndarray, state: tuple, contacts: list, in_contact: np.ndarray, events: list,
                    alive: np.ndarray, t_end: float, stop: bool) -> tuple:
        """The scalar plant's bounds check for the seeds ``idx`` (outside the inner sphere or in contact)."""
        plant = self.template.plant
        X = np.array(state)  # (13, N)
        for n in idx.tolist():
            plant._x = tuple(X[:, n].tolist())
            plant._contact = contacts[n]
            plant._t = t_end
            ev = plant._check_bounds()
            X[:, n] = plant._x
            contacts[n] = plant._contact
            in_contact[n] = bool(plant._contact)
            if ev and alive[n]:
                events[n].extend(ev)
                if stop:
                    alive[n] = False
        plant._contact = set()
        return tuple(X[j].copy() for j in range(13))
