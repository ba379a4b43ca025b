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


_USED = (itf.TRUE_POSE, itf.SETPOINT, itf.MEASURED_POSE, itf.WRENCH_DEMAND, itf.EXTERNAL_WRENCH)


def _namespaces_of(present, name: str) -> list[str]:
    """The namespaces ('/rig2') under which the bag holds ``name`` (a run of ``msbs launch --namespace``)."""
    return sorted(t[:-len(name)] for t in present if t.endswith(name) and t != name and t[:-len(name)].startswith('/'))


def bag_trajectory(bag: Path, *, allow_damaged: bool = False, warn=None, namespace: str = '') -> Any:
    """A :class:`msbs_core.sim.simulation.Trajectory` from the recorded topics (unrecorded signals NaN);
    ``namespace``: the run's ``msbs launch --namespace`` ('rig2' or '/rig2'; '' the root graph)."""
    from msbs_core.sim.simulation import Trajectory

    from msbs_ros.bag.info import read_bag_info

    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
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
    for need in (itf.TRUE_POSE, itf.SETPOINT):
        if need not in data or not data[need][1]:
            others = [f'--namespace {n.lstrip("/")}' for n in _namespaces_of(present, need) if n != ns]
            hint = (f'; the bag holds it in another namespace: {" or ".join(others)}' if others else
                    (' (and none of the root graph: --namespace "")' if ns and need in present else ''))
            raise BagError(bag, f'no {ns + need} messages; the step analysis needs {ns + itf.TRUE_POSE} and '
                                f'{ns + itf.SETPOINT}{hint}')
    poses = [m for _, m in data[itf.TRUE_POSE][1]]
    t = np.array([_stamp(m) for m in poses])
    order = np.argsort(t, kind='stable')
    t, pose = t[order], _pose6([poses[i].pose for i in order])
    sp = [m for _, m in data[itf.SETPOINT][1]]
    t_sp = np.array([_stamp(m) for m in sp])
    o = np.argsort(t_sp, kind='stable')
    setpoint = _hold(t_sp[o], _pose6([sp[i].pose for i in o]), t)

    def held(topic: str, convert) -> np.ndarray:
        if topic not in data or not data[topic][1]:
            return np.full((len(t), 6), np.nan)
        msgs = [m for _, m in data[topic][1]]
        ts = np.array([_stamp(m) for m in msgs])
        o = np.argsort(ts, kind='stable')
        return _hold(ts[o], convert([msgs[i] for i in o]), t)

    measured = held(itf.MEASURED_POSE, lambda ms: _pose6([m.pose.pose for m in ms]))
    demand = held(itf.WRENCH_DEMAND, _wrench6)
    external = held(itf.EXTERNAL_WRENCH, _wrench6)
    from msbs_ros.node_defaults import run_config

    unread = np.full((len(t), len(itf.coil_names(run_config()))), np.nan)  # the run configuration's coils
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


def analyze_bag(bag: Path, *, allow_damaged: bool = False, warn=None, namespace: str = '') -> dict[str, float]:
    """Step-response RMSE per DOF (m, rad) by :func:`msbs_core.sim.experiments.step_rmse`."""
    from msbs_core.sim.experiments import step_rmse

    traj = bag_trajectory(bag, allow_damaged=allow_damaged, warn=warn, namespace=namespace)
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
    """Fig. 14 (step response, with RMSE) and, if the run has drag levels, Fig. 15; PNG files written."""
    from msbs_core.sim.experiments import step_rmse
    from msbs_core.sim.plots import plot_drag, plot_step

    traj = bag_trajectory(bag, allow_damaged=allow_damaged, warn=warn, namespace=namespace)
    folder = bag.parent if bag.is_file() else bag
    output = output or folder.with_name(folder.name + '_plots')
    output.mkdir(parents=True, exist_ok=True)
    windows = step_windows(traj)
    paths = [plot_step(traj, output / 'fig14_step.png', step_rmse(traj, windows) if windows else None,
                       title=f'Step response from {folder.name} (cf. paper Fig. 14)')]
    rows = _drag_rows(traj)
    if rows:
        paths.append(plot_drag(rows, output / 'fig15_drag.png', title=f'Mean commands vs drag, {folder.name}'))
    return paths
