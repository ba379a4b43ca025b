"""The experiment driver's link to msbs_core.sim.experiments: the same schedules, the same analysis.

``schedule(name)`` returns the core's Schedule for 'step' or 'drag' (built from the run configuration, as the
in-process run builds it) or a 'hold' schedule, with a t = 0 setpoint (the equilibrium) and a t = 0 zero
external wrench put first: they change nothing in the loop (both equal the components' reset state) and give
each consumer a first command to wait for.  ``analyse`` turns recorded arrays into the result of
:mod:`msbs_core.sim.report` with the core's analysis functions.
"""
from __future__ import annotations

import numpy as np
from msbs_core.sim import experiments
from msbs_core.sim.builders import model_spec
from msbs_core.sim.report import PAPER_RMSE_SI
from msbs_core.sim.simulation import Schedule, Trajectory

from msbs_ros.node_defaults import run_config

HOLD_DURATION = 5.0  #: s, default length of the hold experiment


def equilibrium() -> np.ndarray:
    """(6,) m, rad: the equilibrium of the configured model (``msbs_core.sim.builders.model_spec``)."""
    return model_spec(run_config()).equilibrium.copy()


def schedule(name: str, duration: float | None = None) -> Schedule:
    cfg = run_config()
    eq = equilibrium()
    if name == 'step':
        sched = experiments.step_schedule(cfg, eq)
    elif name == 'drag':
        sched = experiments.drag_schedule(cfg)
    elif name == 'hold':
        sched = Schedule(HOLD_DURATION)
    else:
        msg = f'experiment {name!r} unknown; expected step, drag or hold'
        raise ValueError(msg)
    sched.setpoints.insert(0, (0.0, eq.copy()))
    sched.wrenches.insert(0, (0.0, np.zeros(6)))
    if duration:
        sched.duration = float(duration)
    return sched


def setpoint_in_force(sched: Schedule, t: np.ndarray) -> np.ndarray:
    """(N, 6) the setpoint each period sees (the last command with effective time <= t + 1e-9)."""
    out = np.tile(equilibrium(), (len(t), 1))
    for t_eff, pose in sorted(sched.setpoints, key=lambda c: c[0]):
        out[t >= t_eff - 1e-9] = pose
    return out


def trajectory(t, pose, measured, currents, demand, estimate, sched: Schedule, dt: float) -> Trajectory:
    n = len(t)
    nan = np.full((n, 6), np.nan)
    return Trajectory(np.asarray(t), np.asarray(pose).reshape(-1, 6), np.asarray(measured).reshape(-1, 6),
                      setpoint_in_force(sched, np.asarray(t)), np.asarray(demand).reshape(-1, 6),
                      np.asarray(estimate).reshape(-1, 6), np.full((n, 8), np.nan),
                      np.asarray(currents).reshape(-1, 8), nan, np.zeros(n, dtype=bool), [], dt)


def analyse(name: str, sched: Schedule, traj: Trajectory) -> dict:
    """Result arrays (see :mod:`msbs_core.sim.report`)."""
    result = {'experiment': np.array(name), 't': traj.t, 'pose': traj.pose, 'setpoint': traj.setpoint,
              'measured': traj.measured, 'currents': traj.currents, 'paper_rmse': PAPER_RMSE_SI}
    if name == 'step':
        windows = [w for w in sched.windows['step'] if w[2] <= traj.t[-1] + traj.dt + 1e-9] or sched.windows['step']
        r = experiments.step_rmse(traj, windows)
        result['rmse'] = np.array([r.get(a, np.nan) for a in experiments.AXES])
    else:
        err = traj.pose - traj.setpoint
        result['rmse'] = np.sqrt(np.nanmean(err * err, axis=0))
    if name == 'drag':
        from msbs_core.sim.simulation import model_spec

        cfg = run_config()
        spec = model_spec(cfg)
        inertia6 = np.concatenate([[spec.mass] * 3, np.diag(spec.inertia)])
        rows = experiments.drag_analysis(traj, sched.windows['drag'], spec.table.stiffness,
                                         spec.table.current_gain, inertia6, spec.equilibrium)
        result['drag'] = np.array([r['applied'] for r in rows])
        result['wrench_estimate'] = np.array([r['estimate'] for r in rows])
        result['mean_commands'] = np.array([r['commands'] for r in rows])
    return result
