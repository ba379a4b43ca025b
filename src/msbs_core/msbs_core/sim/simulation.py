"""The closed loop in one process: every component built from a run configuration and a seed, a schedule run.

Period order (sensor, control law, amplifier, plant; the ROS lockstep graph's order), pose encoding and seeds:
``src/msbs_core/docs/loop.md``.
"""
from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from msbs_core.components.plant import Event
from msbs_core.control import registry
from msbs_core.control.law import encode_pose
from msbs_core.control.pd import PDDesign
from msbs_core.kernel import compiled, pack
from msbs_core.sim.builders import (
    ModelSpec,
    build_amplifier,
    build_controller,
    build_design,
    build_plant,
    build_sensor,
    component_seeds,
    control_period,
    model_spec,
)
from msbs_core.sim.run_config import RunConfig, load_run_config

__all__ = ['ModelSpec', 'Schedule', 'Simulation', 'Trajectory', 'component_seeds', 'model_spec', 'stderr_progress']


@dataclass
class Schedule:
    """Time-stamped commands: ``setpoints`` [(t, pose (6,))], ``wrenches`` [(t, external wrench (6,))], s."""

    duration: float
    setpoints: list[tuple[float, np.ndarray]] = field(default_factory=list)
    wrenches: list[tuple[float, np.ndarray]] = field(default_factory=list)
    windows: dict = field(default_factory=dict)  #: experiment-specific analysis windows


@dataclass
class Trajectory:
    """Arrays per control period k (shape (N, ...)); frames and units as in the module docstrings.

    t (s); pose (true, 6); measured (6, NaN where no sample); setpoint (6); demand (wrench, 6); estimate (Eq. 13
    per sample, 6); commands (n_coils, A); currents (n_coils, A); external (6); saturated (bool); events (touchdowns).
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
    events: list[Event]
    dt: float

    def window(self, t0: float, t1: float) -> np.ndarray:
        """Boolean mask of the periods with t0 <= t < t1."""
        return (self.t >= t0 - 1e-9) & (self.t < t1 - 1e-9)


class Simulation:
    """All components of one run (see the module docstring).

    Args:
        config: a :class:`RunConfig` (default: the shipped ``config/sim.yaml``).
        seed: run seed.  model: 'linear' | 'coil' overriding ``plant.model``.
        noise: False zeroes the sensor noise and quantisation (for exactness tests).
        controller: control-law plugin name (``msbs.controllers``; default the six PD loops).
        engine: 'kernel' (default: the compiled closed loop, :mod:`msbs_core.kernel`, where it expresses the run:
            the linear force model with the six PD loops) or 'python' (the reference, period by period).
    """

    def __init__(self, config: RunConfig | None = None, seed: int = 0, model: str | None = None,
                 noise: bool = True, controller: str = registry.DEFAULT, engine: str = 'kernel') -> None:
        self.engine = compiled.resolve(engine)
        self.config = config = config if config is not None else load_run_config()
        self.spec = spec = model_spec(config, model)
        self.dt = control_period(config)
        self.seed = int(seed)
        # the plant's compiled step loaded now: a caller stepping this plant in real time (the emulated hardware)
        # must not wait for it at its first period
        self.plant = build_plant(config, spec, engine=self.engine)
        self.force_model = self.plant.force_model
        self.sensor = build_sensor(config, self.seed, noise)
        self.amplifier = build_amplifier(config)
        self.design: PDDesign = build_design(config, spec)
        self.controller = (build_controller(config, spec, self.design) if controller == registry.DEFAULT
                           else registry.build(controller, config, spec))
        self.allocator = self.controller.allocator
        self.experiment_rng = np.random.default_rng(component_seeds(self.seed)['experiment'])
        self.stop_on_touchdown = bool(config['plant']['stop_on_touchdown'])

    def kernel_reason(self) -> str | None:
        """None when :meth:`run` uses the compiled loop, else why not (engine 'python', a model or law that the
        kernel does not express)."""
        if self.engine != 'kernel':
            return 'engine python'
        return pack.unsupported(self)

    def reset(self, seed: int | None = None) -> None:
        """Every component back to its initial state (and, with ``seed``, to a new noise stream)."""
        if seed is not None:
            self.seed = int(seed)
        seeds = component_seeds(self.seed)
        self.sensor.reset(seeds['sensor'])
        self.experiment_rng = np.random.default_rng(seeds['experiment'])
        self.amplifier.reset()
        self.controller.reset()
        self.plant.reset()

    def run(self, schedule: Schedule, progress: Callable[[float, float], None] | None = None,
            initial_pose: np.ndarray | None = None) -> Trajectory:
        """Reset, queue the schedule's commands, run ``schedule.duration`` seconds; returns the trajectory.

        ``progress(t, duration)`` is called about every simulated second.  With ``plant.stop_on_touchdown``
        the run ends at the first touchdown (the trajectory is cut there and ``events`` says why).  With the
        kernel engine the whole run is one compiled call (``progress`` is called once, at the end).
        """
        if self.kernel_reason() is None:
            traj = pack.run(self, schedule, initial_pose)
            if progress is not None and len(traj.t):
                progress(float(traj.t[-1]), schedule.duration)
            return traj
        self.reset()
        if initial_pose is not None:
            self.plant.reset(initial_pose)
        for t, pose in schedule.setpoints:
            # a pose6 setpoint travels as position + quaternion, as a driver's PoseStamped carries it
            self.controller.set_setpoint(encode_pose(pose) if len(pose) == 6 else pose, t)
        for t, w in schedule.wrenches:
            self.plant.set_external_wrench(w, t)
        dt = self.dt
        nc = self.amplifier.n_coils
        n = math.floor(schedule.duration / dt + 1e-9)
        plant, sensor, controller, amplifier, allocator = (self.plant, self.sensor, self.controller,
                                                           self.amplifier, self.allocator)
        T, P, Y, R, W, E, U, I, X, S = ([] for _ in range(10))
        events: list[Event] = []
        nan6 = (math.nan,) * 6
        every = max(1, round(1.0 / dt))
        for k in range(n):
            t = k * dt
            pose = plant.pose_tuple()
            y = sensor.sample_tuple(t, pose)
            cmd, w, est = controller.step_tuple(t, y)
            i = amplifier.step_list(cmd)
            T.append(t)
            P.append(pose)
            Y.append(nan6 if y is None else controller.last_measurement)  # as the controller decoded it
            R.append(controller.setpoint)
            W.append(w)
            E.append(est)
            U.append(cmd)
            I.append(i)
            S.append(allocator.saturated)
            ev = plant.step(dt, i)
            X.append(plant.external_wrench)
            if ev:
                events.extend(ev)
                if self.stop_on_touchdown:
                    break
            if progress is not None and k % every == 0 and k:
                progress(t, schedule.duration)
        return Trajectory(np.array(T), np.array(P).reshape(-1, 6), np.array(Y).reshape(-1, 6),
                          np.array(R).reshape(-1, 6), np.array(W).reshape(-1, 6), np.array(E).reshape(-1, 6),
                          np.array(U).reshape(-1, nc), np.array(I).reshape(-1, nc), np.array(X).reshape(-1, 6),
                          np.array(S, dtype=bool), events, dt)


def stderr_progress(label: str) -> Callable[[float, float], None]:
    """A progress callback printing ``label: t / T s`` on stderr (one line, rewritten)."""
    def report(t: float, total: float) -> None:
        print(f'\r{label}: {t:6.1f} / {total:.1f} s simulated', end='', file=sys.stderr, flush=True)
    return report
