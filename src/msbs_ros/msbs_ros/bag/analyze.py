"""``msbs bag analyze`` / ``msbs bag plot``: the paper's step-response RMSE table (Fig. 14) and the mean control
commands vs drag (Fig. 15), computed from a recorded run with the sim core's own analysis functions
(:mod:`msbs_core.sim.experiments`, :mod:`msbs_core.sim.plots`), so a bag gives the numbers ``msbs sim`` gives.

Topics (names from :mod:`msbs_ros.topics`): the true pose (PoseStamped) and the setpoint (PoseStamped,
published on change; held until the next one) are required for the step analysis; the measured pose, wrench
demand and external wrench, if recorded, give the drag plot. Time is the messages' header stamp (the plant's
sim time in lockstep), so the analysis is independent of the wall-clock speed of the run.
The step windows are recovered from the setpoints: for each DOF, from the step away from the equilibrium to
twice the hold time (the return to equilibrium) later, as :func:`msbs_core.sim.experiments.step_schedule`.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from msbs_ros import topics as itf
from msbs_ros.bag.errors import BagError
from msbs_ros.bag.export import read_topics

__all__ = ['analyze_bag', 'bag_trajectory', 'format_table', 'plot_bag', 'step_windows']


def _stamp(msg: Any) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _pose6(msgs: list[Any]) -> np.ndarray:
    from msbs_core.components.rotation import rpy_from_quat_s

    p = np.array([[m.position.x, m.position.y, m.position.z] for m in msgs]).reshape(-1, 3)
    rpy = np.array([rpy_from_quat_s(m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w)
                    for m in msgs]).reshape(-1, 3)
    return np.hstack([p, rpy])


def _wrench6(msgs: list[Any]) -> np.ndarray:
    return np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z,
                      m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z] for m in msgs]).reshape(-1, 6)


def _hold(t_src: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Zero-order hold of (t_src, values) sampled at t; NaN before the first sample."""
    idx = np.searchsorted(t_src, t + 1e-9, side='right') - 1
    out = np.full((len(t), values.shape[1]), np.nan)
    ok = idx >= 0
    out[ok] = values[idx[ok]]
    return out


_USED = (itf.TRUE_POSE, itf.POSE_BATCH, itf.SETPOINT, itf.MEASURED_POSE, itf.WRENCH_DEMAND, itf.EXTERNAL_WRENCH)


class _Stamp:
    __slots__ = ('sec', 'nanosec')

    def __init__(self, ns: int) -> None:
        self.sec, self.nanosec = divmod(int(ns), 1_000_000_000)


class _Header:
    __slots__ = ('stamp',)

    def __init__(self, ns: int) -> None:
        self.stamp = _Stamp(ns)


class _PeriodPose:
    """One period's true pose out of a pose batch, shaped as the PoseStamped the analysis reads."""

    __slots__ = ('header', 'pose')

    def __init__(self, ns: int, pose: Any) -> None:
        self.header, self.pose = _Header(ns), pose


def batch_period_ns(batches: list[Any]) -> int:
    """The period of a pose batch's poses (ns): the most common step between consecutive batches in the order
    given (the next batch's stamp minus this one's, over its pose count; a reset or a gap gives another), else
    the run configuration's control rate."""
    from collections import Counter

    stamps = [(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec, len(m.poses)) for m in batches]
    steps = Counter((b - a) // n for (a, n), (b, _) in zip(stamps, stamps[1:]) if n and b > a and (b - a) % n == 0)
    if steps:
        return int(steps.most_common(1)[0][0])
    from msbs_ros.node_defaults import run_config

    return round(1e9 / float(run_config()['control']['rate']))


def unbatch(batches: list[tuple[int, Any]]) -> list[tuple[int, Any]]:
    """(log time, pose batch) -> (log time, one period's pose) for every pose of every batch (poses[i] of a batch
    stamped t is the pose of t + i dt: the interface table's ``/msbs/plant/pose_batch``)."""
    if not batches:
        return []
    dt = batch_period_ns([m for _, m in batches])
    out = []
    for log, m in batches:
        t0 = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        out.extend((log, _PeriodPose(t0 + i * dt, pose)) for i, pose in enumerate(m.poses))
    return out


def _true_poses(data: dict[str, Any]) -> None:
    """The true pose from the pose batch when the bag holds no per-period pose topic (``msbs launch --record`` of
    step and drag records the batch: it costs the chain nothing per period)."""
    if (itf.TRUE_POSE not in data or not data[itf.TRUE_POSE][1]) and itf.POSE_BATCH in data:
        data[itf.TRUE_POSE] = (itf.TOPIC_BY_NAME[itf.TRUE_POSE].type, unbatch(data[itf.POSE_BATCH][1]))


def _namespaces_of(present, name: str) -> list[str]:
    """The namespaces ('/rig2') under which the bag holds ``name`` (a run of ``msbs launch --namespace``)."""
    return sorted(t[:-len(name)] for t in present if t.endswith(name) and t != name and t[:-len(name)].startswith('/'))


def bag_trajectory(bag: Path, *, allow_damaged: bool = False, warn=None, namespace: str = '', epoch: int = -1) -> Any:
    """A :class:`msbs_core.sim.simulation.Trajectory` from the recorded topics (unrecorded signals NaN);
    ``namespace``: the run's ``msbs launch --namespace`` ('rig2' or '/rig2'; '' the root graph); ``epoch``: which
    run from t = 0 of a bag with resets (:func:`epoch_bounds`; -1 the last, 0 the first)."""
    from msbs_core.sim.simulation import Trajectory

    from msbs_ros.bag.info import read_bag_info

    ns = itf.absolute_namespace(namespace)
    info = read_bag_info(bag, verify=False)
    present = {t.name: t.type for t in info.topics}
    named = {name: ns + name for name in _USED}  # the interface table's name -> the bag's
    for name, recorded in named.items():
        expected = itf.TOPIC_BY_NAME[name].type
        if recorded in present and present[recorded] != expected:
            raise BagError(bag, f'topic {recorded} has type {present[recorded]}; the analysis expects {expected}')
    read = read_topics(bag, [named[n] for n in _USED if named[n] in present], allow_damaged=allow_damaged,
                       warn=warn)
    data = {name: read[recorded] for name, recorded in named.items() if recorded in read}
    _true_poses(data)
    data.pop(itf.POSE_BATCH, None)
    for need in (itf.TRUE_POSE, itf.SETPOINT):
        if need not in data or not data[need][1]:
            others = [f'--namespace {n.lstrip("/")}' for n in _namespaces_of(present, need) if n != ns]
            hint = (f'; the bag holds it in another namespace: {" or ".join(others)}' if others else
                    (' (and none of the root graph: --namespace "")' if ns and need in present else ''))
            raise BagError(bag, f'no {ns + need} messages; the step analysis needs {ns + itf.TRUE_POSE} (or '
                                f'{ns + itf.POSE_BATCH}) and {ns + itf.SETPOINT}{hint}')
    from msbs_ros.node_defaults import run_config

    n_coils = len(itf.coil_names(run_config()))  # the run configuration's coils
    bounds = epoch_bounds([log for log, _ in data[itf.TRUE_POSE][1]], [_stamp(m) for _, m in data[itf.TRUE_POSE][1]])
    out = []
    for first, last in zip(bounds, [*bounds[1:], None], strict=True):
        # an epoch: the messages logged from its first true pose to the next epoch's (the schedules' stamps are the
        # run's time base, the same in every epoch: the setpoints and wrenches published once apply to each)
        begin = data[itf.TRUE_POSE][1][first][0]
        end = data[itf.TRUE_POSE][1][last][0] if last is not None else None
        part = {name: [m for log, m in msgs if log >= begin and (end is None or log < end)]
                for name, (_, msgs) in data.items() if name not in _SCHEDULES}
        part.update({name: [m for _, m in msgs] for name, (_, msgs) in data.items() if name in _SCHEDULES})
        out.append(_trajectory(part, n_coils, Trajectory))
    return out[epoch]


def epoch_bounds(log_ns, stamps) -> list[int]:
    """Indices in log order of the first true pose of each epoch: a stamp back at (or near) 0 after a later one is
    a reset (``msbs sim-ctl reset``: the simulation again from t = 0, stamps from 0)."""
    order = np.argsort(np.asarray(log_ns), kind='stable')
    st = np.asarray(stamps, dtype=float)[order]
    starts = [0] + [int(i) + 1 for i in np.flatnonzero(np.diff(st) < -1e-6)]
    return [int(order[i]) for i in starts]


def bag_epochs(bag: Path, *, allow_damaged: bool = False, warn=None, namespace: str = '') -> int:
    """How many epochs (runs from t = 0, split at resets) the bag's true pose (or pose batch) holds."""
    from msbs_ros.bag.info import read_bag_info

    ns = itf.absolute_namespace(namespace)
    recorded = {t.name: t.type for t in read_bag_info(bag, verify=False).topics}
    found = [n for n in (itf.TRUE_POSE, itf.POSE_BATCH) if recorded.get(ns + n) == itf.TOPIC_BY_NAME[n].type]
    if not found:
        return 0  # none (or of another type): bag_trajectory says which
    name = ns + found[0]
    msgs = read_topics(bag, [name], allow_damaged=allow_damaged, warn=warn)[name][1]
    if found[0] == itf.POSE_BATCH:
        msgs = unbatch(msgs)
    return len(epoch_bounds([log for log, _ in msgs], [_stamp(m) for _, m in msgs]))


_SCHEDULES = (itf.SETPOINT, itf.EXTERNAL_WRENCH)  #: published once ahead, effective in every epoch


def _trajectory(data: dict[str, list[Any]], n_coils: int, Trajectory) -> Any:
    poses = data[itf.TRUE_POSE]
    t = np.array([_stamp(m) for m in poses])
    order = np.argsort(t, kind='stable')
    t, pose = t[order], _pose6([poses[i].pose for i in order])
    sp = data[itf.SETPOINT]
    t_sp = np.array([_stamp(m) for m in sp])
    o = np.argsort(t_sp, kind='stable')
    setpoint = _hold(t_sp[o], _pose6([sp[i].pose for i in o]), t)

    def held(topic: str, convert) -> np.ndarray:
        msgs = data.get(topic, [])
        if not msgs:
            return np.full((len(t), 6), np.nan)
        ts = np.array([_stamp(m) for m in msgs])
        o = np.argsort(ts, kind='stable')
        return _hold(ts[o], convert([msgs[i] for i in o]), t)

    measured = held(itf.MEASURED_POSE, lambda ms: _pose6([m.pose.pose for m in ms]))
    demand = held(itf.WRENCH_DEMAND, _wrench6)
    external = held(itf.EXTERNAL_WRENCH, _wrench6)
    unread = np.full((len(t), n_coils), np.nan)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    return Trajectory(t=t, pose=pose, measured=measured, setpoint=setpoint, demand=demand,
                      estimate=np.full((len(t), 6), np.nan), commands=unread, currents=unread.copy(), external=external,
                      saturated=np.zeros(len(t), bool), events=[], dt=dt)


def step_windows(traj: Any, tol: float = 1e-12) -> list[tuple[int, float, float]]:
    """(DOF, t_start, t_end) per stepped DOF: step away from the first setpoint, then twice its hold."""
    sp = traj.setpoint
    ok = np.all(np.isfinite(sp), axis=1)
    if not ok.any():
        return []
    t, sp = traj.t[ok], sp[ok]
    eq = sp[0]
    windows = []
    for j in range(6):
        away = np.abs(sp[:, j] - eq[j]) > tol
        if not away.any():
            continue
        i0 = int(np.argmax(away))
        back = ~away[i0:]
        if not back.any():
            continue
        i1 = i0 + int(np.argmax(back))
        t0, hold = float(t[i0]), float(t[i1] - t[i0])
        windows.append((j, t0, t0 + 2 * hold))
    return windows


def analyze_bag(bag: Path, *, allow_damaged: bool = False, warn=None, namespace: str = '',
                epoch: int = -1) -> dict[str, float]:
    """Step-response RMSE per DOF (m, rad) by :func:`msbs_core.sim.experiments.step_rmse`, of one epoch."""
    from msbs_core.sim.experiments import step_rmse

    traj = bag_trajectory(bag, allow_damaged=allow_damaged, warn=warn, namespace=namespace, epoch=epoch)
    windows = step_windows(traj)
    if not windows:
        raise BagError(bag, f'no step in {itf.SETPOINT}: not a step-experiment run')
    return step_rmse(traj, windows)


def format_table(rmse: dict[str, float]) -> str:
    """The RMSE table in the paper's units (mm, deg)."""
    from msbs_core import units

    lines = ['DOF     RMSE', '-----   ----------']
    for name in units.POSE_NAMES:
        value = rmse.get(name, float('nan'))
        if not np.isfinite(value):  # said, not left out: the bag holds no settled step of this DOF
            lines.append(f'{name:7s} -          not enough data: no settled step of this DOF in the bag')
            continue
        lin = name in ('x', 'y', 'z')
        value *= 1e3 if lin else 1 / units.DEG
        lines.append(f'{name:7s} {value:.4f} {"mm" if lin else "deg"}')
    return '\n'.join(lines)


def _drag_rows(traj: Any) -> list[dict]:
    """Fig. 15 rows: per constant external drag level, the mean body-frame commands over its second half."""
    from msbs_core.sim.experiments import mean_body_commands

    fx = traj.external[:, 0]
    ok = np.isfinite(fx) & np.all(np.isfinite(traj.measured), axis=1) & np.all(np.isfinite(traj.demand), axis=1)
    if ok.sum() < 2:
        return []
    rows = []
    change = np.flatnonzero(np.diff(fx) != 0) + 1
    for seg in np.split(np.arange(len(fx)), change):
        seg = seg[ok[seg]]
        if len(seg) < 4:
            continue
        tail = seg[len(seg) // 2:]
        rows.append({'applied': float(fx[tail[0]]),
                     'commands': mean_body_commands(traj.measured[tail], traj.demand[tail]).tolist()})
    return rows if len(rows) > 1 else []


def plot_bag(bag: Path, output: Path | None = None, *, allow_damaged: bool = False, warn=None,
             namespace: str = '') -> list[Path]:
    """Fig. 14 (step response, with RMSE) and, if the run has drag levels, Fig. 15; PNG files written; a bag with
    resets gets a set per epoch (``fig14_step_epoch1.png``, ...)."""
    from msbs_core.sim.experiments import step_rmse
    from msbs_core.sim.plots import plot_drag, plot_step

    folder = bag.parent if bag.is_file() else bag
    output = output or folder.with_name(folder.name + '_plots')
    n = max(1, bag_epochs(bag, allow_damaged=allow_damaged, warn=warn, namespace=namespace))
    paths = []
    for epoch in range(n):
        traj = bag_trajectory(bag, allow_damaged=allow_damaged, warn=warn, namespace=namespace, epoch=epoch)
        output.mkdir(parents=True, exist_ok=True)
        tag, said = (f'_epoch{epoch}', f', epoch {epoch}') if n > 1 else ('', '')
        windows = step_windows(traj)
        paths.append(plot_step(traj, output / f'fig14_step{tag}.png', step_rmse(traj, windows) if windows else None,
                               title=f'Step response from {folder.name}{said} (cf. paper Fig. 14)'))
        rows = _drag_rows(traj)
        if rows:
            paths.append(plot_drag(rows, output / f'fig15_drag{tag}.png',
                                   title=f'Mean commands vs drag, {folder.name}{said}'))
    return paths
