"""The control-law contract (PD, LQG and every plugin meet it) and the pose checks the laws share.

Poses cross the controller's interfaces as a message carries them (geometry_msgs/Pose): position (3,) m and
unit quaternion (4,) [x, y, z, w], a 7-vector, decoded once here to roll-pitch-yaw (REP 103 fixed axes); a
6-vector (x, y, z, roll, pitch, yaw) is taken as already decoded.  Why the in-process loop encodes its
setpoints too: ``src/msbs_core/docs/loop.md``.
"""
from __future__ import annotations

import logging
import math
from typing import Any, Protocol, runtime_checkable

import numpy as np

from msbs_core import units
from msbs_core.components.command_queue import CommandQueue
from msbs_core.components.rotation import quat_from_rpy, rpy_from_quat_s
from msbs_core.control.allocation import Allocator
from msbs_core.errors import InputError

log = logging.getLogger(__name__)

AXES = units.POSE_NAMES
Pose6 = tuple[float, float, float, float, float, float]


@runtime_checkable
class ControlLaw(Protocol):
    """What the loop, the controller node and the batch use of a control law; public members only.

    ``step``/``step_tuple(t, y)``: one control period at t (s) with measurement y ((7,) pose7, (6,) pose6 or
    None = no new sample) -> (current commands (8,) A, wrench demand (6,) N / N m, estimated external wrench
    (6,)), rig frame.  ``set_setpoint(pose, effective_time)`` queues a setpoint ((6,) or (7,)); ``setpoint`` is
    the active one (pose6); ``last_measurement`` the last measurement as decoded (pose6, None before the
    first); ``reset()`` back to the equilibrium; ``allocator`` turns wrenches into currents; ``design`` is
    the law's design (with ``table() -> str``).
    """

    allocator: Allocator
    design: Any

    def step(self, t: float, measurement: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def step_tuple(self, t: float, y: tuple[float, ...] | None) -> tuple[list[float], tuple, tuple]: ...

    def set_setpoint(self, pose: np.ndarray, effective_time: float = 0.0) -> None: ...

    @property
    def setpoint(self) -> Pose6: ...

    @property
    def last_measurement(self) -> Pose6 | None: ...

    def reset(self) -> None: ...


def encode_pose(pose6) -> np.ndarray:
    """pose6 (6,) x, y, z (m), roll, pitch, yaw (rad) -> (7,) position and unit quaternion [x, y, z, w]."""
    p = np.asarray(pose6, dtype=float).reshape(6)
    return np.concatenate([p[:3], quat_from_rpy(float(p[3]), float(p[4]), float(p[5]))])


def decode_pose(pose) -> tuple[float, ...]:
    """(7,) position + quaternion [x, y, z, w] -> pose6 tuple (x, y, z, roll, pitch, yaw); a (6,) passes as is."""
    if len(pose) == 7:
        return (pose[0], pose[1], pose[2], *rpy_from_quat_s(pose[3], pose[4], pose[5], pose[6]))
    return tuple(pose)


def checked_measurement(measurement) -> tuple[float, ...] | None:
    """A measurement as ``step`` takes it: (7,) pose7 or (6,) pose6, finite (InputError otherwise), as a tuple of
    floats; None (no new sample) passes through."""
    if measurement is None:
        return None
    m = np.asarray(measurement, dtype=float).ravel()
    if m.size not in (6, 7) or not np.all(np.isfinite(m)):
        raise InputError(f'controller measurement: expected 7 (position, quaternion) or 6 (pose6) finite '
                         f'values, got {m.tolist()}')
    return tuple(m.tolist())


def checked_setpoint(pose, equilibrium: np.ndarray, operating_range: np.ndarray) -> np.ndarray:
    """A setpoint, (6,) m, rad or (7,) position + unit quaternion, checked (InputError if not 6/7 finite numbers
    or not a unit quaternion) and clamped, with a warning, to ``equilibrium +- operating_range``; pose6 (6,)."""
    try:
        r = np.asarray(pose, dtype=float).ravel()
        if r.size not in (6, 7):
            raise ValueError
    except (TypeError, ValueError):
        raise InputError(f'setpoint: expected 6 numbers (x, y, z, roll, pitch, yaw) or 7 (position, '
                         f'quaternion x, y, z, w), got {pose!r}') from None
    if not np.all(np.isfinite(r)):
        raise InputError(f'setpoint: every value must be finite, got {r.tolist()}')
    if r.size == 7:
        norm = math.sqrt(sum(v * v for v in r[3:].tolist()))
        if abs(norm - 1.0) > 1e-6:
            raise InputError(f'setpoint: quaternion {r[3:].tolist()} has norm {norm:.9f}; expected a unit one')
        r = np.array(decode_pose(r.tolist()))
    lo = equilibrium - operating_range
    hi = equilibrium + operating_range
    clamped = np.clip(r, lo, hi)
    if np.any(clamped != r):
        bad = [f'{AXES[j]}={r[j]:.6g} -> {clamped[j]:.6g}' for j in range(6) if clamped[j] != r[j]]
        log.warning('setpoint outside the operating range (equilibrium +- %s), clamped: %s',
                    np.asarray(operating_range).tolist(), ', '.join(bad))
    return clamped


class SetpointLaw:
    """The setpoint and measurement half of a :class:`ControlLaw`, shared by the PD and LQG laws.

    Setpoints are checked and clamped (:func:`checked_setpoint`), queued by effective time
    (:class:`~msbs_core.components.command_queue.CommandQueue`) and applied by :meth:`update_setpoint` at the
    start of a step; a subclass reacts to a new one in :meth:`on_setpoint` and records the decoded measurement in
    ``last_measurement`` (pose6, None before the first).

    Args:
        equilibrium: (6,) pose the law is designed about (m, rad).
        operating_range: (6,) half-widths about the equilibrium the setpoint is clamped to (m, rad).
    """

    def __init__(self, equilibrium: np.ndarray, operating_range: np.ndarray) -> None:
        self.equilibrium = np.asarray(equilibrium, dtype=float).reshape(6)
        self.operating_range = np.asarray(operating_range, dtype=float).reshape(6)
        self._queue = CommandQueue('setpoint')
        self._setpoint: Pose6 = tuple(float(v) for v in self.equilibrium)
        self.last_measurement: Pose6 | None = None

    @property
    def setpoint(self) -> Pose6:
        """The active setpoint, pose6 (m, rad)."""
        return self._setpoint

    def clamp_setpoint(self, pose: np.ndarray) -> np.ndarray:
        """:func:`checked_setpoint` with this law's equilibrium and operating range; pose6 (6,)."""
        return checked_setpoint(pose, self.equilibrium, self.operating_range)

    def set_setpoint(self, pose: np.ndarray, effective_time: float = 0.0) -> None:
        """Queue a setpoint ((6,) or (7,), checked and clamped) applied by the first step at or after
        ``effective_time`` (s)."""
        self._queue.push(tuple(float(v) for v in self.clamp_setpoint(pose)), effective_time)

    def update_setpoint(self, t: float) -> Pose6:
        """Apply the setpoint commands due at step time t (s); returns the active setpoint."""
        r = self._queue.pop_due(t)
        if r is not None:
            self._setpoint = r
            self.on_setpoint(r)
        return self._setpoint

    def reset_setpoint(self) -> None:
        """Setpoint back to the equilibrium, queued setpoints dropped, no measurement yet."""
        self._queue.clear()
        self._setpoint = tuple(float(v) for v in self.equilibrium)
        self.last_measurement = None
        self.on_setpoint(self._setpoint)

    def on_setpoint(self, r: Pose6) -> None:
        """Called with each setpoint that becomes active (pose6); the default does nothing."""
