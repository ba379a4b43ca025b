"""``msbs bag plot BAG --scene [--at T] [-o FILE.png]``: the rig and the model at time T of a recorded bag.

T is simulated time (the messages' header stamps, s); the scene is the run configuration's rig (``--config``, else
``$MSBS_SIM_CONFIG`` over the shipped one, as the nodes read it: the bag does not carry the rig file) with the
newest true pose, measured pose and coil currents stamped at or before T and every touchdown up to T.  Drawing:
:mod:`msbs_core.sim.scene_plot`.
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from msbs_core.errors import InputError

from msbs_ros import topics

_STREAMS = (topics.TRUE_POSE, topics.MEASURED_POSE, topics.COIL_CURRENTS)
#: recorded topic -> the stream it carries: the full-rate topics and their display-rate samples (what ``msbs launch
#: --record`` records of step and drag runs)
_CARRIES = {**{t: t for t in _STREAMS}, **{topics.sampled(t): t for t in _STREAMS}}
_WANTED = (*_CARRIES, topics.PLANT_EVENTS, topics.CURRENT_LIMIT)


@dataclass
class BagState:
    """What the bag says at time ``t`` (s): poses (7,) [x, y, z, qx, qy, qz, qw] with their stamps."""

    t: float
    pose: np.ndarray
    pose_t: float
    measured: np.ndarray | None = None
    currents: np.ndarray | None = None  #: (n,) A, in the order of ``coil_names``
    coil_names: tuple[str, ...] = ()  #: the recorded JointState's names (empty if it had none)
    current_limit: float | None = None  #: A
    touchdowns: list[tuple[np.ndarray, str, float]] = field(default_factory=list)


def _stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _pose7(pose) -> np.ndarray:
    p, o = pose.position, pose.orientation
    return np.array([p.x, p.y, p.z, o.x, o.y, o.z, o.w])


def state_at(path: Path, at: float | None = None) -> BagState:
    """The newest state at or before ``at`` (s of header stamps; None: the bag's last true pose)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    newest: dict[str, tuple[float, object]] = {}
    touchdowns = []
    limit = None
    try:
        reader = AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_JAZZY))
    except Exception as exc:  # noqa: BLE001 - rosbags raises several kinds for an unreadable bag
        raise InputError(f'{path}: not a readable bag ({exc})') from None
    with reader:
        conns = [c for c in reader.connections if c.topic in _WANTED]
        if not any(_CARRIES.get(c.topic) == topics.TRUE_POSE for c in conns):
            raise InputError(f'{path}: no {topics.TRUE_POSE} (or {topics.sampled(topics.TRUE_POSE)}) recorded; the '
                             'scene needs the true pose')
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            stream = _CARRIES.get(conn.topic, conn.topic)
            if conn.topic == topics.CURRENT_LIMIT:
                limit = float(msg.data)
                continue
            t = _stamp(msg)
            if at is not None and t > at + 1e-9:
                continue
            if conn.topic == topics.PLANT_EVENTS:
                for s in msg.status:
                    if s.name == 'touchdown':
                        v = {kv.key: kv.value for kv in s.values}
                        touchdowns.append((np.array([float(v[k]) for k in 'xyz']), v.get('surface', s.message),
                                           float(v['t'])))
            elif stream not in newest or t >= newest[stream][0]:
                newest[stream] = (t, msg)
    if topics.TRUE_POSE not in newest:
        raise InputError(f'{path}: no {topics.TRUE_POSE} at or before t = {at} s')
    pose_t, pose_msg = newest[topics.TRUE_POSE]
    measured = newest.get(topics.MEASURED_POSE)
    currents = newest.get(topics.COIL_CURRENTS)
    return BagState(t=pose_t if at is None else float(at), pose=_pose7(pose_msg.pose), pose_t=pose_t,
                    measured=None if measured is None else _pose7(measured[1].pose.pose),
                    currents=None if currents is None else np.asarray(currents[1].effort, dtype=float),
                    coil_names=() if currents is None else tuple(currents[1].name),
                    current_limit=limit, touchdowns=touchdowns)


def scene_of(state: BagState, config: str | Path | None = None):
    """The shapes of the scene of ``state``: the rig of the run configuration ``config`` (None: the nodes' one,
    ``$MSBS_SIM_CONFIG`` over the shipped)."""
    from msbs_core.sim.scene import scene_builder

    from msbs_ros.node_defaults import run_config

    builder = scene_builder(run_config(None if config is None else str(config)))
    if state.current_limit:
        builder.current_limit = state.current_limit
    return builder.frame(state.pose, state.measured, rig_currents(state, [c.name for c in builder.rig.coils]),
                         state.touchdowns)


def rig_currents(state: BagState, coils: list[str]) -> np.ndarray | None:
    """The recorded currents in the order of the rig's ``coils``; None if none were recorded or they belong to
    another rig (another count, or other names)."""
    c = state.currents
    if c is None or len(c) != len(coils):
        return None
    names = list(state.coil_names)
    if not names or names == coils:
        return c
    return c[[names.index(n) for n in coils]] if sorted(names) == sorted(coils) else None


def plot_scene(path: Path, output: Path | None = None, at: float | None = None,
               config: str | Path | None = None) -> Path:
    """Draw the scene of bag ``path`` at ``at`` into ``output`` (default ``<bag>_scene.png`` beside the bag) on the
    rig of the run configuration ``config`` (see :func:`scene_of`)."""
    import sys

    from msbs_core.sim.scene_plot import save_scene

    state = state_at(path, at)
    output = Path(output) if output is not None else Path(path).parent / f'{Path(path).name}_scene.png'
    p = state.pose
    shapes = scene_of(state, config)
    n_rig = sum(1 for s in shapes if s.group == 'coils')
    note = ''
    if state.currents is None:
        note = ' (no currents recorded)'
    elif n_rig != len(state.currents):
        note = f' ({len(state.currents)} currents recorded, the rig has {n_rig} coils: drawn uncoloured)'
        print(f'msbs bag plot: warning: {path}: {note[2:-1]}; pass the run\'s configuration with --config',
              file=sys.stderr)
    title = (f'{Path(path).name} at t = {state.pose_t:.3f} s: model at x {p[0] * 1e3:.3f}, y {p[1] * 1e3:.3f}, '
             f'z {p[2] * 1e3:.3f} mm' + note)
    return save_scene(shapes, output, title)


def add_scene_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--scene`` and ``--at`` to ``msbs bag plot``; with ``--scene`` the verb draws the scene instead."""
    plain = parser.get_default('func')
    parser.add_argument('--scene', action='store_true', help='draw the rig and the model at time --at (3D PNG; '
                        '-o is then the PNG file, default <bag>_scene.png)')
    parser.add_argument('--at', type=_time, default=None, metavar='T', help='with --scene: simulated time in s '
                        '(header stamps; default: the last true pose)')
    parser.add_argument('--config', default=None, metavar='RUN.yaml', help='with --scene: the run configuration '
                        'whose rig (plant.rig_file) is drawn (default $MSBS_SIM_CONFIG over the shipped one)')

    def run(args: argparse.Namespace) -> int:
        if not args.scene:
            return plain(args)
        from msbs_core.cli.args import output_file

        out = output_file(args.output, '-o', ('.png',)) if args.output else None
        print(plot_scene(Path(args.path), out, args.at, args.config))
        return 0
    parser.set_defaults(func=run)


def _time(text: str) -> float:
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
    if not math.isfinite(value) or not 0 <= value <= 1e6:
        raise argparse.ArgumentTypeError(f'{text!r}: expected seconds in [0, 1e6]')
    return value
