"""Vectorised batch simulation: N seeds of the linear force model in lock-step, for design studies.

Seed k of a batch reproduces ``Simulation(config, seed=k).run(schedule)`` bit for bit: the same period order
through the same components' public steps on (N,) arrays, the plant's RK4 code generated in its array form.
How and why it is exact: ``src/msbs_core/docs/loop.md`` ("The batch").  Only the linear force model and the six
PD loops are vectorised (InputError otherwise).
"""
from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from msbs_core.components.plant import Event
from msbs_core.components.rk4_code import ArrayDialect
from msbs_core.components.rotation import quat_from_rpy_a, rpy_from_quat_a
from msbs_core.components.sensor import NOISE_BLOCK, noise_block
from msbs_core.control.law import encode_pose
from msbs_core.control.pd import PDController, eq13_period_estimate, filtered_rate, pd_wrench
from msbs_core.errors import InputError
from msbs_core.kernel import compiled, pack
from msbs_core.sim import experiments
from msbs_core.sim.run_config import RunConfig, load_run_config
from msbs_core.sim.simulation import Schedule, Simulation, Trajectory, component_seeds


@dataclass
class BatchTrajectory(Trajectory):
    """The trajectories of N seeds over K control periods (frames and units as :class:`Trajectory`).

    t (K,) s; pose, measured (NaN where no sample), demand, estimate (N, K, 6); commands, currents (N, K, n_coils) A;
    setpoint, external (K, 6) (the same for every seed); saturated (N, K) bool; events: per seed, its
    touchdowns; length (N,): periods of each seed's trajectory (shorter than K when ``stop_on_touchdown`` ended
    it; the arrays are NaN / False after it); seeds (N,); dt s.
    """

    length: np.ndarray
    seeds: tuple[int, ...]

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


def _as0d(values) -> list[np.ndarray]:
    """Python floats as 0-d float64 arrays (same values; numpy combines those with arrays faster)."""
    return [np.array(float(v)) for v in values]


class _Sensors:
    """The laser sensor of every seed: each seed's own noise stream, quantisation, encoding, latency."""

    def __init__(self, template, seeds: tuple[int, ...]) -> None:
        self.rngs = [np.random.default_rng(component_seeds(s)['sensor']) for s in seeds]
        self.template = template
        self.resolution = [float(r) for r in template.resolution]
        self.noise = np.empty((len(seeds), NOISE_BLOCK, 6))
        self.noise_i = NOISE_BLOCK
        self.next_sample = 0
        self.buffer: deque[np.ndarray] = deque()

    def sample(self, t: float, pose: tuple) -> np.ndarray | None:
        """(N, 7) measured pose7 due at t (s) for the true poses (six (N,) arrays), or None (no sample due)."""
        s = self.template
        if t + 1e-9 < self.next_sample / s.rate:
            return None
        self.next_sample += 1
        if self.noise_i >= NOISE_BLOCK:
            for n, rng in enumerate(self.rngs):
                self.noise[n] = noise_block(rng, s.noise_std)
            self.noise_i = 0
        e = self.noise[:, self.noise_i, :]
        self.noise_i += 1
        m6 = []
        for j, res in enumerate(self.resolution):
            v = pose[j] + e[:, j]
            m6.append(v if res == 0.0 else (np.rint(v / res) + 0.0) * res)
        y7 = np.column_stack([m6[0], m6[1], m6[2], *quat_from_rpy_a(m6[3], m6[4], m6[5])])
        if not self.buffer:
            self.buffer.extend([y7] * s.delay_samples)
        self.buffer.append(y7)
        return self.buffer.popleft()


class _Controllers:
    """The six PD loops of every seed: the template law's setpoint queue and gains, its functions on arrays."""

    def __init__(self, law: PDController, n: int) -> None:
        self.law = law
        self.kp, self.kd, self.inertia6 = _as0d(law.kp), _as0d(law.kd), _as0d(law.inertia6)
        self.tau_d = law.design.tau_d
        self.eq = tuple(law.equilibrium.tolist())
        self.eq0 = _as0d(self.eq)
        self.terms = [(j, q, np.array(k)) for j, q, k in law.stiffness_terms]
        self.zeros = [np.zeros(n)] * 6
        self.rest = [np.full(n, v) for v in self.eq]
        self.active: tuple | None = None
        self.y_last: list[np.ndarray] | None = None
        self.d_last: list | None = None
        self.t_last = 0.0

    def step(self, t: float, y7: np.ndarray | None) -> tuple:
        """One period at t (s) -> (decoded measurement or None, demand, estimate, currents (N, n_coils), saturated)."""
        r = self.law.update_setpoint(t)
        if r is not self.active:
            self.active = r
            self.r, self.ff = _as0d(r), _as0d(self.law.feedforward_wrench)
        measured = None
        if y7 is not None:
            y = measured = [y7[:, 0], y7[:, 1], y7[:, 2], *rpy_from_quat_a(y7[:, 3], y7[:, 4], y7[:, 5], y7[:, 6])]
            if self.y_last is None:
                d = acc = self.zeros
            else:
                d, acc = filtered_rate(self.tau_d, t - self.t_last, self.d_last, y, self.y_last)
            self.y_last, self.d_last, self.t_last = y, d, t
        else:
            y = self.y_last if self.y_last is not None else self.rest
            d = self.d_last if self.d_last is not None else self.zeros
            acc = self.zeros
        w = pd_wrench(self.kp, self.kd, self.r, y, d, self.ff)
        cmd, scale, saturated = self.law.allocator.allocate_array(w)
        est = eq13_period_estimate(self.inertia6, acc, y, self.eq0, self.terms, scale, w)
        return measured, w, est, cmd, saturated


class _Amplifiers:
    """The amplifiers of every seed: transport delay, current clip, first-order lag (the template's)."""

    def __init__(self, amp, n: int) -> None:
        if amp.voltage_limit is not None:
            raise InputError('batch: a supply voltage limit is not modelled in the batch; run the seeds one by one')
        self.a, self.b, self.limit = np.array(amp.a), np.array(1.0 - amp.a), np.array(amp.limit)
        self.line: deque[np.ndarray] = deque([np.zeros((n, amp.n_coils))] * amp.delay_periods)
        self.i = np.zeros((n, amp.n_coils))

    def step(self, cmd: np.ndarray) -> np.ndarray:
        self.line.append(cmd)
        u = self.line.popleft()
        self.i = self.a * self.i + self.b * np.minimum(np.maximum(u, -self.limit), self.limit)
        return self.i


class _Plants:
    """The plant of every seed: the template's generated RK4 code in its array form and its touchdown rule."""

    def __init__(self, plant, x0: np.ndarray, dt: float, stop: bool) -> None:
        n = len(x0)
        self.plant = plant
        self.rk4 = plant.integrator(ArrayDialect())
        self.state = tuple(x0[:, j].copy() for j in range(13))
        self.h = dt / plant.substeps
        self.stop = stop
        self.contacts = [frozenset()] * n
        self.in_contact = np.zeros(n, dtype=bool)
        self.events: list[list[Event]] = [[] for _ in range(n)]
        self.alive = np.ones(n, dtype=bool)

    def step(self, t: float, currents: np.ndarray) -> tuple:
        """Integrate every seed over the period from t (s) with ``currents`` (N, n_coils); returns the external wrench
        held over it."""
        p = self.plant
        ext = p.external_wrench_at(t)
        consts = p.period_constants(p.force_model.constant_wrench(currents).T, ext)
        self.state = self.rk4(self.state, self.h, p.substeps, consts, None)
        return ext

    def touchdowns(self, t_end: float) -> None:
        """The plant's own bounds check at t_end (s) for the seeds outside its clear box or in contact."""
        if self.plant.bounds is None:
            return
        x0, x1, x2 = self.state[:3]
        b = self.plant.clear_box
        check = self.in_contact | ~((b[0] < x0) & (x0 < b[1]) & (b[2] < x1) & (x1 < b[3]) & (b[4] < x2) & (x2 < b[5]))
        if not check.any():
            return
        X = np.array(self.state)  # (13, N)
        for n in np.nonzero(check)[0].tolist():
            x, self.contacts[n], ev = self.plant.check_bounds(tuple(X[:, n].tolist()), self.contacts[n], t_end)
            X[:, n] = x
            self.in_contact[n] = bool(self.contacts[n])
            if ev and self.alive[n]:
                self.events[n].extend(ev)
                if self.stop:
                    self.alive[n] = False
        self.state = tuple(X[j].copy() for j in range(13))


class _Recorder:
    """Per-period arrays of the batch, cut and transposed into a :class:`BatchTrajectory` at the end."""

    def __init__(self, n_periods: int, n: int, dt: float, n_coils: int = 8) -> None:
        self.dt = dt
        self.T = np.arange(n_periods) * dt  # k * dt, as the scalar loop computes t
        self.P, self.Y, self.W, self.E = (np.full((n_periods, n, 6), np.nan) for _ in range(4))
        self.U, self.I = (np.full((n_periods, n, n_coils), np.nan) for _ in range(2))
        self.R, self.X = np.empty((n_periods, 6)), np.empty((n_periods, 6))
        self.S = np.zeros((n_periods, n), dtype=bool)
        self.length = np.zeros(n, dtype=np.int64)

    def finish(self, used: int, events: list, seeds: tuple[int, ...]) -> BatchTrajectory:
        for n in range(len(seeds)):  # a stopped seed's samples after its stop are not part of its trajectory
            if self.length[n] < used:
                for arr in (self.P, self.Y, self.W, self.E, self.U, self.I):
                    arr[self.length[n]:used, n] = np.nan
                self.S[self.length[n]:used, n] = False
        sl = slice(0, used)

        def per_seed(a: np.ndarray) -> np.ndarray:
            return a[sl].transpose(1, 0, 2).copy()
        return BatchTrajectory(self.T[sl], per_seed(self.P), per_seed(self.Y), self.R[sl], per_seed(self.W),
                               per_seed(self.E), per_seed(self.U), per_seed(self.I), self.X[sl], self.S[sl].T.copy(),
                               events, self.dt, self.length, seeds)


class BatchSimulation:
    """N seeds of the linear-model closed loop in lock-step (see the module docstring).

    Args:
        config: a :class:`RunConfig` (default: the shipped ``config/sim.yaml``).
        seeds: run seeds (each as ``Simulation(config, seed=...)``); at least one.
        model: 'linear', or 'coil' with the kernel engine (the Python reference below vectorises the linear
            model only: 'coil' with engine 'python' raises InputError).
        noise: False zeroes the sensor noise and quantisation, as in :class:`Simulation`.
        engine: 'kernel' (default: every seed in one call of the compiled loop, spread over the CPUs) or 'python'
            (the vectorised reference below).
    """

    def __init__(self, config: RunConfig | None = None, seeds: Sequence[int] = (0,), model: str = 'linear',
                 noise: bool = True, engine: str = 'kernel') -> None:
        self.engine = compiled.resolve(engine)
        if model != 'linear' and self.engine != 'kernel':
            raise InputError(f'batch simulation: model {model!r} is not vectorised in the Python engine (only the '
                             "linear force model is); use the kernel engine or run Simulation(config, seed, "
                             "model='coil') per seed")
        self.seeds = tuple(int(s) for s in seeds)
        if not self.seeds:
            raise InputError('batch simulation: expected at least one seed, got none')
        self.config = config if config is not None else load_run_config()
        # the scalar simulation of the first seed: every component's parameters, the controller design (refused
        # designs raise here as they do there), the command queues, the plant's code generator and bounds check
        self.template = Simulation(self.config, seed=self.seeds[0], model=model, noise=noise, engine=self.engine)
        reason = self.template.kernel_reason() if self.engine == 'kernel' else None
        if reason is not None:
            raise InputError(f'batch simulation: {reason}; run Simulation(config, seed, engine=\'python\') per seed')
        self.dt = self.template.dt

    def _run_kernel(self, schedule: Schedule, x0: np.ndarray) -> BatchTrajectory:
        """Every seed in one call of the compiled loop (``kernel.pack.run_batch_arrays``), recorded as the
        reference records (NaN and False after a seed's end)."""
        base = pack.pack(self.template, schedule)
        out, used, n_events = pack.run_batch_arrays(
            [{**base, 'x0': x0[m], 'noise': pack.pack_noise(self.template, schedule, seed)}
             for m, seed in enumerate(self.seeds)])
        k = int(used.max())
        longest = int(np.argmax(used))
        for m, length in enumerate(used.tolist()):
            for name in ('P', 'Y', 'W', 'E', 'U', 'I'):
                out[name][m, length:k] = np.nan
            out['S'][m, length:k] = False
        sl = slice(0, k)
        return BatchTrajectory(np.arange(k) * self.dt, out['P'][:, sl], out['Y'][:, sl], out['R'][longest, sl],
                               out['W'][:, sl], out['E'][:, sl], out['U'][:, sl], out['I'][:, sl],
                               out['X'][longest, sl], out['S'][:, sl],
                               [pack.events_of(out, n_events, m, self.dt) for m in range(len(self.seeds))],
                               self.dt, used.astype(np.int64), self.seeds)

    def _initial_states(self, initial_pose: np.ndarray | None) -> np.ndarray:
        """(N, 13) plant states at rest: the scalar plant's reset, per seed."""
        plant, n = self.template.plant, len(self.seeds)
        if initial_pose is None:
            return np.tile(np.array(plant.state_tuple()), (n, 1))
        poses = np.asarray(initial_pose, dtype=float)
        poses = np.tile(poses, (n, 1)) if poses.shape == (6,) else poses
        if poses.shape != (n, 6):
            raise InputError(f'batch initial_pose: expected shape (6,) or ({n}, 6), got {poses.shape}')
        x0 = np.empty((n, 13))
        for k in range(n):
            plant.reset(poses[k])
            x0[k] = plant.state_tuple()
        plant.reset()
        return x0

    def run(self, schedule: Schedule, progress: Callable[[float, float], None] | None = None,
            initial_pose: np.ndarray | None = None) -> BatchTrajectory:
        """Run ``schedule`` for every seed; ``progress(t, duration)`` about every simulated second.

        ``initial_pose``: (6,) for every seed or (N, 6) one per seed (default: the equilibrium at rest).
        """
        sim, n, dt = self.template, len(self.seeds), self.dt
        sim.reset()
        x0 = self._initial_states(initial_pose)
        if self.engine == 'kernel':
            return self._run_kernel(schedule, x0)
        for t, pose in schedule.setpoints:  # the same commands for every seed, queued once
            sim.controller.set_setpoint(encode_pose(pose) if len(pose) == 6 else pose, t)
        for t, w in schedule.wrenches:
            sim.plant.set_external_wrench(w, t)
        sensors, laws = _Sensors(sim.sensor, self.seeds), _Controllers(sim.controller, n)
        amps, plants = _Amplifiers(sim.amplifier, n), _Plants(sim.plant, x0, dt, sim.stop_on_touchdown)
        n_periods = math.floor(schedule.duration / dt + 1e-9)
        rec = _Recorder(n_periods, n, dt, sim.amplifier.n_coils)
        every = max(1, round(1.0 / dt))
        used = n_periods
        with np.errstate(divide='ignore', invalid='ignore'):  # where() discards the branch not taken
            for k in range(n_periods):
                t = k * dt
                px, py, pz, qx, qy, qz, qw = plants.state[:7]
                pose = (px, py, pz, *rpy_from_quat_a(qx, qy, qz, qw))
                measured, w, est, cmd, saturated = laws.step(t, sensors.sample(t, pose))
                i = amps.step(cmd)
                if measured is not None:
                    rec.Y[k] = np.column_stack(measured)
                rec.P[k], rec.R[k], rec.W[k], rec.E[k] = np.column_stack(pose), laws.active, np.column_stack(w), \
                    np.column_stack(est)
                rec.U[k], rec.I[k], rec.S[k] = cmd, i, saturated
                rec.X[k] = plants.step(t, i)
                rec.length[plants.alive] = k + 1
                plants.touchdowns((k + 1) * dt)
                if plants.stop and not plants.alive.any():
                    used = k + 1
                    break
                if progress is not None and k % every == 0 and k:
                    progress(t, schedule.duration)
        return rec.finish(used, plants.events, self.seeds)
