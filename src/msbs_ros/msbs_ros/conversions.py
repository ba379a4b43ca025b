"""Messages <-> numpy arrays, at the edge of the graph. SI and REP 103 on both sides: nothing is rescaled here.

Every ``*_from_msg`` checks what it reads (length, names, finiteness, unit quaternion) and raises
:class:`msbs_core.errors.InputError` naming the topic, so a node can reject and count a bad message instead of
passing a non-finite value into the core.  Float64 fields carry float64 values unchanged, so the lockstep graph
sees the very numbers the in-process simulation sees.

Angles: pose6 = (x, y, z, roll, pitch, yaw), REP 103 fixed-axis roll about x, pitch about y, yaw about z
(R = Rz(yaw) Ry(pitch) Rx(roll)); quaternions are (x, y, z, w) as geometry_msgs/Quaternion.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import (
    PoseStamped,
    PoseWithCovarianceStamped,
    TwistStamped,
    WrenchStamped,
)
from msbs_core.components import rotation
from msbs_core.errors import InputError
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from msbs_ros.topics import COIL_NAMES, RIG_FRAME

NS = 1_000_000_000
QUATERNION_TOLERANCE = 1e-6  #: | |q| - 1 | above this is not a unit quaternion


# ---- time -------------------------------------------------------------------------------------------------
def ns_to_stamp(ns: int) -> Time:
    """Integer nanoseconds -> builtin_interfaces/Time (exact)."""
    ns = int(ns)
    return Time(sec=ns // NS, nanosec=ns % NS)


def stamp_to_ns(stamp: Time) -> int:
    """builtin_interfaces/Time -> integer nanoseconds (exact)."""
    return int(stamp.sec) * NS + int(stamp.nanosec)


def seconds_to_ns(t: float) -> int:
    """Seconds -> nearest integer nanoseconds."""
    return round(float(t) * NS)


def header(ns: int, frame_id: str = RIG_FRAME) -> Header:
    return Header(stamp=ns_to_stamp(ns), frame_id=frame_id)


# ---- rotations --------------------------------------------------------------------------------------------
def euler_to_quaternion(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """REP 103 fixed-axis roll, pitch, yaw (rad) -> unit quaternion (4,) (x, y, z, w).

    The sim core's own function, so the graph rounds exactly as the in-process simulation does.
    """
    return rotation.quat_from_rpy(float(roll), float(pitch), float(yaw))


def quaternion_to_euler(q: Sequence[float]) -> np.ndarray:
    """Unit quaternion (x, y, z, w) -> (roll, pitch, yaw) (3,) rad, REP 103 fixed axes; pitch in [-pi/2, pi/2]."""
    return np.array(rotation.rpy_from_quat_s(*(float(v) for v in q)))


def pose6_to_position_quaternion(pose6: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(pose6, dtype=float)
    return p[:3].copy(), euler_to_quaternion(*p[3:6])


# ---- checks -----------------------------------------------------------------------------------------------
def _finite(values: np.ndarray, topic: str, what: str) -> np.ndarray:
    if not np.all(np.isfinite(values)):
        msg = f'{topic}: {what} has a non-finite value {values.tolist()}; expected finite numbers'
        raise InputError(msg)
    return values


def _unit_quaternion(q: np.ndarray, topic: str) -> np.ndarray:
    _finite(q, topic, 'orientation')
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > QUATERNION_TOLERANCE:
        msg = f'{topic}: orientation {q.tolist()} has norm {norm:.9f}; expected a unit quaternion'
        raise InputError(msg)
    return q


# ---- poses ------------------------------------------------------------------------------------------------
def pose_stamped(ns: int, position: Sequence[float], quaternion: Sequence[float],
                 frame_id: str = RIG_FRAME) -> PoseStamped:
    """Position (3,) m and quaternion (4,) (x, y, z, w) -> PoseStamped."""
    msg = PoseStamped(header=header(ns, frame_id))
    _fill_pose(msg.pose, position, quaternion)
    return msg


def _fill_pose(pose, position: Sequence[float], quaternion: Sequence[float]) -> None:
    p = pose.position
    p.x, p.y, p.z = (float(v) for v in position)
    o = pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in quaternion)


def _read_pose(pose, topic: str) -> tuple[np.ndarray, np.ndarray]:
    position = _finite(np.array([pose.position.x, pose.position.y, pose.position.z]), topic, 'position')
    o = pose.orientation
    quaternion = _unit_quaternion(np.array([o.x, o.y, o.z, o.w]), topic)
    return position, quaternion


def pose_from_msg(msg: PoseStamped, topic: str = 'pose') -> tuple[np.ndarray, np.ndarray]:
    """PoseStamped -> position (3,) m, quaternion (4,) (x, y, z, w); InputError if non-finite / not unit."""
    return _read_pose(msg.pose, topic)


def pose6_from_msg(msg: PoseStamped | PoseWithCovarianceStamped, topic: str = 'pose') -> np.ndarray:
    """A pose message -> pose6 (6,) = x, y, z m, roll, pitch, yaw rad."""
    pose = msg.pose.pose if isinstance(msg, PoseWithCovarianceStamped) else msg.pose
    position, quaternion = _read_pose(pose, topic)
    return np.concatenate([position, quaternion_to_euler(quaternion)])


def measured_pose_msg(ns: int, pose6: Sequence[float], noise_std: Sequence[float],
                      frame_id: str = RIG_FRAME) -> PoseWithCovarianceStamped:
    """Measured pose6 (6,) and the sensor's noise standard deviations (6,) (m, rad) -> PoseWithCovarianceStamped.

    Covariance: diag(noise_std**2), row-major 6x6 over (x, y, z, rotation about X, Y, Z).
    """
    position, quaternion = pose6_to_position_quaternion(pose6)
    msg = PoseWithCovarianceStamped(header=header(ns, frame_id))
    _fill_pose(msg.pose.pose, position, quaternion)
    msg.pose.covariance = covariance_from_std(noise_std).ravel().tolist()
    return msg


def measurement_msg(ns: int, y: Sequence[float], noise_std: Sequence[float],
                    frame_id: str = RIG_FRAME) -> PoseWithCovarianceStamped:
    """A sensor output, (7,) position + quaternion (copied unchanged) or (6,) pose6 -> PoseWithCovarianceStamped."""
    if len(y) == 6:
        return measured_pose_msg(ns, y, noise_std, frame_id)
    msg = PoseWithCovarianceStamped(header=header(ns, frame_id))
    _fill_pose(msg.pose.pose, y[:3], y[3:7])
    msg.pose.covariance = covariance_from_std(noise_std).ravel().tolist()
    return msg


def covariance_from_std(noise_std: Sequence[float]) -> np.ndarray:
    """Noise standard deviations (6,) -> 6x6 diagonal covariance."""
    std = np.asarray(noise_std, dtype=float)
    if std.shape != (6,):
        msg = f'noise_std must have 6 entries (x, y, z, roll, pitch, yaw), got shape {std.shape}'
        raise InputError(msg)
    return np.diag(std ** 2)


def setpoint_msg(ns: int, pose6: Sequence[float], frame_id: str = RIG_FRAME) -> PoseStamped:
    """Setpoint pose6 effective at ``ns`` -> PoseStamped."""
    position, quaternion = pose6_to_position_quaternion(pose6)
    return pose_stamped(ns, position, quaternion, frame_id)


# ---- twist / wrench ---------------------------------------------------------------------------------------
def twist_stamped(ns: int, linear: Sequence[float], angular: Sequence[float],
                  frame_id: str = RIG_FRAME) -> TwistStamped:
    msg = TwistStamped(header=header(ns, frame_id))
    msg.twist.linear.x, msg.twist.linear.y, msg.twist.linear.z = (float(v) for v in linear)
    msg.twist.angular.x, msg.twist.angular.y, msg.twist.angular.z = (float(v) for v in angular)
    return msg


def twist_from_msg(msg: TwistStamped, topic: str = 'twist') -> np.ndarray:
    t = msg.twist
    return _finite(np.array([t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z]),
                   topic, 'twist')


def wrench_stamped(ns: int, wrench: Sequence[float], frame_id: str = RIG_FRAME) -> WrenchStamped:
    """Wrench (6,) = force N, moment N m -> WrenchStamped."""
    w = np.asarray(wrench, dtype=float)
    if w.shape != (6,):
        msg = f'a wrench has 6 entries (Fx, Fy, Fz, Mx, My, Mz), got shape {w.shape}'
        raise InputError(msg)
    msg = WrenchStamped(header=header(ns, frame_id))
    msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = (float(v) for v in w[:3])
    msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = (float(v) for v in w[3:])
    return msg


def wrench_from_msg(msg: WrenchStamped, topic: str = 'wrench') -> np.ndarray:
    """WrenchStamped -> (6,) force N, moment N m; InputError if non-finite."""
    f, m = msg.wrench.force, msg.wrench.torque
    return _finite(np.array([f.x, f.y, f.z, m.x, m.y, m.z]), topic, 'wrench')


# ---- coil currents ----------------------------------------------------------------------------------------
def currents_msg(ns: int, currents: Sequence[float], frame_id: str = '',
                 names: Sequence[str] = COIL_NAMES) -> JointState:
    """Coil currents (n,) A -> JointState(name=names, effort=A); ``frame_id``: the run id on the amplifier's
    currents (a JointState has no frame; see the interface table); ``names``: the rig's (``topics.coil_names``)."""
    c = np.asarray(currents, dtype=float)
    if c.shape != (len(names),):
        msg = f'coil currents must have {len(names)} entries, got shape {c.shape}'
        raise InputError(msg)
    return JointState(header=header(ns, frame_id), name=list(names), effort=c.tolist())


def currents_from_msg(msg: JointState, topic: str = 'currents', coils: Sequence[str] = COIL_NAMES) -> np.ndarray:
    """JointState -> currents (n,) A in the order of ``coils`` (the rig's; a message may list them in any order)."""
    effort = np.asarray(msg.effort, dtype=float)
    names = list(msg.name)
    if effort.shape != (len(coils),):
        msg_ = f'{topic}: {effort.size} efforts; expected {len(coils)} ({coils[0]}..{coils[-1]}, amperes)'
        raise InputError(msg_)
    if names and names != list(coils):
        if sorted(names) != sorted(coils):
            msg_ = f'{topic}: joint names {names}; expected {list(coils)}'
            raise InputError(msg_)
        effort = effort[[names.index(n) for n in coils]]
    return _finite(effort, topic, 'effort')


def currents_list(msg: JointState, topic: str = 'currents', coils: Sequence[str] = COIL_NAMES) -> list[float]:
    """:func:`currents_from_msg` as a list, for the chain's per-period inputs: the usual message (the coils named in
    order, finite) read without numpy, any other through :func:`currents_from_msg` and its checks."""
    e = msg.effort
    if len(e) == len(coils) and list(msg.name) == list(coils):
        c = e.tolist()
        if all(map(math.isfinite, c)):
            return c
    return currents_from_msg(msg, topic, coils).tolist()
