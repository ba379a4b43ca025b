"""The paper's experiments as schedules of time-stamped commands, and their analysis on plain arrays.

Schedules: :func:`step_schedule` (Fig. 14), :func:`drag_schedule` (Fig. 15), :func:`calibration_schedule` (random
loads), :func:`gravity_calibration_schedule` (pitching, JAXA style).  Analysis (arrays in, numbers out, so the
bag tools get the same figures from a recording): :func:`step_rmse` (Sec. 3.4's RMSE), :func:`eq13_estimate`
(Eq. 13 over a window), :func:`mean_body_commands` (Fig. 15), :func:`fit_calibration`.  The procedures in full:
``src/msbs_core/docs/experiments.md``.
"""
from __future__ import annotations

import numpy as np

from msbs_core import units
from msbs_core.components.rotation import matrix_from_rpy
from msbs_core.errors import InputError
from msbs_core.sim.builders import model_spec
from msbs_core.sim.run_config import RunConfig
from msbs_core.sim.simulation import Schedule, Trajectory

AXES = units.POSE_NAMES


# ---------------------------------------------------------------------------------------------- schedules
def step_schedule(config: RunConfig, equilibrium: np.ndarray) -> Schedule:
    """Fig. 14's step sequence; ``windows['step']`` = [(axis index, t_start, t_end)]."""
    eq = np.asarray(equilibrium, dtype=float)
    settle = config.number('experiments.step.settle', nonneg=True)
    hold = config.number('experiments.step.hold', positive=True)
    amp = np.array(config.vector('experiments.step.amplitude'))
    sched = Schedule(settle + 12 * hold)
    windows = []
    for j in range(6):
        t0 = settle + 2 * hold * j
        up = eq.copy()
        up[j] += amp[j]
        sched.setpoints += [(t0, up), (t0 + hold, eq.copy())]
        windows.append((j, t0, t0 + 2 * hold))
    sched.windows['step'] = windows
    return sched


def drag_schedule(config: RunConfig) -> Schedule:
    """Fig. 15's drag sweep; ``windows['drag']`` = [(drag N, t_avg_start, t_avg_end)]."""
    levels = config.vector('experiments.drag.levels', None)
    settle = config.number('experiments.drag.settle', nonneg=True)
    avg = config.number('experiments.drag.average', positive=True)
    sched = Schedule(len(levels) * (settle + avg))
    windows = []
    for n, d in enumerate(levels):
        t0 = n * (settle + avg)
        sched.wrenches.append((t0, np.array([d, 0.0, 0.0, 0.0, 0.0, 0.0])))
        windows.append((d, t0 + settle, t0 + settle + avg))
    sched.windows['drag'] = windows
    return sched


def calibration_schedule(config: RunConfig, rng: np.random.Generator) -> Schedule:
    """Random known loads; ``windows['loads']`` = [(load (6,), t0, t1, 'fit' | 'test')]."""
    fs = np.array(config.vector('experiments.calibrate.full_scale', nonneg=True))
    n_fit = int(config['experiments']['calibrate']['fit_loads'])
    n_test = int(config['experiments']['calibrate']['test_loads'])
    settle = config.number('experiments.calibrate.settle', nonneg=True)
    avg = config.number('experiments.calibrate.average', positive=True)
    loads = rng.uniform(-1.0, 1.0, size=(n_fit + n_test, 6)) * fs
    sched = Schedule(len(loads) * (settle + avg))
    windows = []
    for n, load in enumerate(loads):
        t0 = n * (settle + avg)
        sched.wrenches.append((t0, load))
        windows.append((load, t0 + settle, t0 + settle + avg, 'fit' if n < n_fit else 'test'))
    sched.windows['loads'] = windows
    return sched


def gravity_calibration_schedule(config: RunConfig, equilibrium: np.ndarray) -> Schedule:
    """The model pitched in turn to each angle; ``windows['pitch']`` = [(pitch rad, t0, t1)]."""
    pitches = np.radians(config.vector('experiments.calibrate.pitch_deg', None))
    settle = config.number('experiments.calibrate.settle', nonneg=True)
    avg = config.number('experiments.calibrate.average', positive=True)
    hold = 2 * settle + avg  # pitching is a larger move than a load change: settle twice as long
    sched = Schedule(len(pitches) * hold)
    windows = []
    for n, th in enumerate(pitches):
        pose = np.asarray(equilibrium, dtype=float).copy()
        pose[4] = th
        t0 = n * hold
        sched.setpoints.append((t0, pose))
        windows.append((float(th), t0 + 2 * settle, t0 + hold))
    sched.windows['pitch'] = windows
    return sched


# ---------------------------------------------------------------------------------------------- analysis
def step_rmse(traj: Trajectory, windows: list[tuple[int, float, float]], measured: bool = False) -> dict:
    """RMSE per DOF (m, rad) by the procedure of ``docs/experiments.md``; keys x y z roll pitch yaw."""
    response = traj.measured if measured else traj.pose
    out = {}
    for j, t0, t1 in windows:
        m = traj.window(t0, t1)
        err = response[m, j] - traj.setpoint[m, j]
        err = err[np.isfinite(err)]
        out[AXES[j]] = float(np.sqrt(np.mean(err * err))) if err.size else float('nan')
    return out


def _finite_rows(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ok = np.all(np.isfinite(y), axis=1)
    return t[ok], y[ok]


def eq13_estimate(t: np.ndarray, measured: np.ndarray, currents: np.ndarray, stiffness: np.ndarray,
                  current_gain: np.ndarray, inertia6: np.ndarray, equilibrium: np.ndarray) -> np.ndarray:
    """Mean external wrench (6,) N, N m over the given samples by Eq. 13 (``docs/experiments.md``).

    Args: t (N,) s; measured (N, 6) pose; currents (N, 8) A; stiffness K 6x6; current_gain B 6x8;
    inertia6 (6,) mass and principal inertias; equilibrium (6,).
    """
    ts, ys = _finite_rows(np.asarray(t), np.asarray(measured))
    ok = np.all(np.isfinite(np.asarray(measured)), axis=1)
    f_msbs = (ys - equilibrium) @ np.asarray(stiffness).T + np.asarray(currents)[ok] @ np.asarray(current_gain).T
    return np.asarray(inertia6) * mean_acceleration(ts, ys) - f_msbs.mean(axis=0)


def mean_acceleration(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Mean acceleration (6,) over a window: twice the quadratic coefficient of a least-squares parabola
    through each measured coordinate (N, 6) against t (N,).  Uses every sample, so sensor noise enters as
    sigma * sqrt(720 / N) / T^2 instead of through the end-point velocities of finite differences."""
    tc = np.asarray(t) - np.mean(t)
    V = np.column_stack([tc * tc, tc, np.ones_like(tc)])
    coef, *_ = np.linalg.lstsq(V, np.asarray(y), rcond=None)
    return 2.0 * coef[0]


def mean_body_commands(measured: np.ndarray, demand: np.ndarray) -> np.ndarray:
    """Mean wrench demand (6,) in the body frame (rotated by the measured attitude)."""
    ok = np.all(np.isfinite(measured), axis=1)
    R = matrix_from_rpy(measured[ok, 3:])
    d = demand[ok]
    f = np.einsum('nji,nj->ni', R, d[:, :3])
    m = np.einsum('nji,nj->ni', R, d[:, 3:])
    return np.concatenate([f.mean(axis=0), m.mean(axis=0)])


def drag_analysis(traj: Trajectory, windows: list, stiffness: np.ndarray, current_gain: np.ndarray,
                  inertia6: np.ndarray, equilibrium: np.ndarray) -> list[dict]:
    """Per drag level: applied, Eq. 13 estimate (x), relative error %, the full estimate and mean commands."""
    rows = []
    for d, t0, t1 in windows:
        m = traj.window(t0, t1)
        est = eq13_estimate(traj.t[m], traj.measured[m], traj.currents[m], stiffness, current_gain, inertia6,
                            equilibrium)
        rows.append({'applied': float(d), 'estimated': float(est[0]),
                     'error_pct': float(100.0 * (est[0] - d) / d) if d else float('nan'),
                     'estimate': est.tolist(),
                     'commands': mean_body_commands(traj.measured[m], traj.demand[m]).tolist()})
    return rows


def window_features(traj: Trajectory, t0: float, t1: float) -> np.ndarray:
    """Calibration features of one window: mean currents (8) and a constant 1."""
    m = traj.window(t0, t1)
    return np.concatenate([traj.currents[m].mean(axis=0), [1.0]])


def fit_calibration(features: np.ndarray, loads: np.ndarray) -> np.ndarray:
    """Least-squares calibration matrix C (6 x F) with loads ~= features @ C.T (minimum-norm if rank-deficient:
    the allocator keeps the currents in B's 6-dimensional row space, so 2 of the 8 current directions never
    vary)."""
    C, *_ = np.linalg.lstsq(np.asarray(features), np.asarray(loads), rcond=None)
    return C.T


def apply_calibration(C: np.ndarray, features: np.ndarray) -> np.ndarray:
    return np.asarray(features) @ np.asarray(C).T


def calibration_analysis(traj: Trajectory, windows: list, full_scale: np.ndarray) -> dict:
    """Fit on the 'fit' loads, check on the 'test' loads; errors in % of full scale per component."""
    fit = [(window_features(traj, t0, t1), load) for load, t0, t1, kind in windows if kind == 'fit']
    test = [(window_features(traj, t0, t1), load) for load, t0, t1, kind in windows if kind == 'test']
    C = fit_calibration(np.array([f for f, _ in fit]), np.array([lo for _, lo in fit]))
    est = apply_calibration(C, np.array([f for f, _ in test]))
    err_pct = 100.0 * (est - np.array([lo for _, lo in test])) / np.asarray(full_scale)
    return {'matrix': C.tolist(), 'n_fit': len(fit), 'n_test': len(test),
            'max_abs_error_pct_fs': dict(zip(AXES_WRENCH, np.abs(err_pct).max(axis=0).tolist(), strict=True)),
            'rms_error_pct_fs': dict(zip(AXES_WRENCH, np.sqrt((err_pct ** 2).mean(axis=0)).tolist(), strict=True))}


AXES_WRENCH = ('Fx', 'Fy', 'Fz', 'Mx', 'My', 'Mz')


def gravity_calibration_analysis(traj: Trajectory, windows: list, stiffness: np.ndarray, current_gain: np.ndarray,
                                 weight: float, equilibrium: np.ndarray) -> dict:
    """Axial-channel calibration from pitching: the body-axial magnetic force the balance infers,
    ``[R^T (W0 + K (y - r_eq) + B i)]_x`` with W0 = [0, 0, weight, 0, 0, 0], against the known value
    ``-m g sin(pitch)`` with m g = ``weight`` (N; the magnetic force carries the weight, whose body-x component
    that is).
    Fits ``inferred = scale * known + offset``; a perfect balance gives scale 1, offset 0."""
    known, inferred = [], []
    w0 = np.array([0.0, 0.0, weight])
    for _th, t0, t1 in windows:
        m = traj.window(t0, t1)
        y = traj.measured[m]
        ok = np.all(np.isfinite(y), axis=1)
        y, i = y[ok], traj.currents[m][ok]
        f_rig = w0 + (y - equilibrium) @ np.asarray(stiffness)[:3].T + i @ np.asarray(current_gain)[:3].T
        R = matrix_from_rpy(y[:, 3:])
        f_body = np.einsum('nji,nj->ni', R, f_rig)
        inferred.append(float(f_body[:, 0].mean()))
        known.append(float(-weight * np.sin(np.mean(y[:, 4]))))
    A = np.column_stack([known, np.ones(len(known))])
    (scale, offset), *_ = np.linalg.lstsq(A, np.array(inferred), rcond=None)
    resid = np.array(inferred) - (scale * np.array(known) + offset)
    return {'pitch_deg': [float(np.degrees(w[0])) for w in windows], 'known_axial_N': known,
            'inferred_axial_N': inferred, 'scale': float(scale), 'offset_N': float(offset),
            'max_residual_N': float(np.abs(resid).max())}


# ---- named experiments, as a driver runs them on the node graph ------------------------------------------
EXPERIMENTS = ('step', 'drag', 'hold')
HOLD_DURATION = 5.0  #: s, default length of the hold experiment


def named_schedule(cfg: RunConfig, name: str, duration: float | None = None) -> Schedule:
    """The schedule of experiment ``name`` ('step', 'drag' or 'hold'), with a t = 0 setpoint (the equilibrium) and
    a t = 0 zero external wrench first: both equal the components' reset state, so they change nothing in the
    loop and give each consumer a first command to wait for.  ``duration`` overrides the experiment's length."""
    eq = model_spec(cfg).equilibrium.copy()
    if name == 'step':
        sched = step_schedule(cfg, eq)
    elif name == 'drag':
        sched = drag_schedule(cfg)
    elif name == 'hold':
        sched = Schedule(HOLD_DURATION)
    else:
        raise InputError(f'experiment {name!r} unknown; expected one of {", ".join(EXPERIMENTS)}')
    sched.setpoints.insert(0, (0.0, eq.copy()))
    sched.wrenches.insert(0, (0.0, np.zeros(6)))
    if duration:
        sched.duration = float(duration)
    return sched


def setpoint_in_force(sched: Schedule, t: np.ndarray, equilibrium: np.ndarray) -> np.ndarray:
    """(N, 6) the setpoint each period sees (the last command with effective time <= t + 1e-9)."""
    out = np.tile(equilibrium, (len(t), 1))
    for t_eff, pose in sorted(sched.setpoints, key=lambda c: c[0]):
        out[t >= t_eff - 1e-9] = pose
    return out


def recorded_trajectory(cfg: RunConfig, sched: Schedule, t, pose, measured=None, currents=None, demand=None,
                        estimate=None) -> Trajectory:
    """A :class:`Trajectory` from arrays recorded on the graph (NaN where a stream was not recorded)."""
    t = np.asarray(t, dtype=float)
    n = len(t)
    nan6 = np.full((n, 6), np.nan)
    nan8 = np.full((n, model_spec(cfg).table.current_gain.shape[1]), np.nan)  # one column per coil

    def arr(a, blank):
        return blank if a is None else np.asarray(a, dtype=float).reshape(blank.shape)
    eq = model_spec(cfg).equilibrium.copy()
    return Trajectory(t, arr(pose, nan6), arr(measured, nan6), setpoint_in_force(sched, t, eq), arr(demand, nan6),
                      arr(estimate, nan6), nan8.copy(), arr(currents, nan8), nan6.copy(), np.zeros(n, dtype=bool),
                      [], 1.0 / cfg.number('control.rate', positive=True))


def analyse(cfg: RunConfig, name: str, sched: Schedule, traj: Trajectory) -> dict:
    """The result arrays of a named experiment (the layout of :mod:`msbs_core.sim.report`)."""
    from msbs_core.sim.report import PAPER_RMSE_SI

    result = {'experiment': np.array(name), 't': traj.t, 'pose': traj.pose, 'setpoint': traj.setpoint,
              'measured': traj.measured, 'currents': traj.currents, 'paper_rmse': PAPER_RMSE_SI}
    if len(traj.t) == 0:
        result['rmse'] = np.full(6, np.nan)
    elif name == 'step':
        windows = [w for w in sched.windows['step'] if w[2] <= traj.t[-1] + traj.dt + 1e-9] or sched.windows['step']
        r = step_rmse(traj, windows)
        result['rmse'] = np.array([r.get(a, np.nan) for a in AXES])
    else:
        err = traj.pose - traj.setpoint
        result['rmse'] = np.sqrt(np.nanmean(err * err, axis=0))
    if name == 'drag':
        spec = model_spec(cfg)
        inertia6 = np.concatenate([[spec.mass] * 3, np.diag(spec.inertia)])
        rows = drag_analysis(traj, sched.windows['drag'], spec.table.stiffness, spec.table.current_gain, inertia6,
                             spec.equilibrium)
        result['drag'] = np.array([r['applied'] for r in rows])
        result['wrench_estimate'] = np.array([r['estimate'] for r in rows])
        result['mean_commands'] = np.array([r['commands'] for r in rows])
    return result
