"""The rig's hardware interface: a ros2_control-style lifecycle that every rig implementation follows.

The controller sees the rig only through topics (the interface table in ``msbs_ros/nodes/README.md``); the rig
node (:mod:`msbs_ros.hardware.node`) turns those topics into calls of one :class:`RigInterface`:

    unconfigured --on_configure--> inactive --on_activate--> active --on_deactivate--> inactive
         ^                            |                      |  read() / write() each period
         +--------on_cleanup----------+                      +--on_error--> unconfigured (safe state)

- ``on_configure(config)``: allocate, open the device, check it answers and drives the rig's coil count
  (``n_coils``, from the run's rig file); nothing moves.
- ``on_activate()``: start the command interface **at the state**: the held command is the coils' actual currents
  read now, so the first write applies what is already flowing and nothing jumps.
- ``read(t)``: the state interfaces: measured pose (position + quaternion) if a new sample is there, the actual
  coil currents, and, where the implementation knows it (an emulation), the true pose and twist and touchdowns.
- ``write(t, commands)``: the command interface: the n coil currents (A) for the coming control period.
- ``on_deactivate()``: ramp the currents to zero and stop commanding.
- ``on_error(reason)``: something failed (device silent, bad packets): bring the coils to zero, return to
  unconfigured.
- ``on_cleanup()``: release everything.

Every callback returns :class:`CallbackReturn`; :class:`Lifecycle` enforces the transitions (a ``read`` while
inactive is a :class:`LifecycleError`).  How to write an implementation: ``hardware/README.md``.
"""
from __future__ import annotations

import enum
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from msbs_core.errors import MsbsError

N_COILS = 8  #: the paper rig's coil count (an implementation's ``n_coils`` before on_configure)


class CallbackReturn(enum.Enum):
    SUCCESS = 'success'
    FAILURE = 'failure'
    ERROR = 'error'


class State(enum.Enum):
    UNCONFIGURED = 'unconfigured'
    INACTIVE = 'inactive'
    ACTIVE = 'active'
    FINALIZED = 'finalized'


class LifecycleError(MsbsError):
    """A lifecycle call in the wrong state (e.g. read() before on_activate())."""


@dataclass
class Reading:
    """One read() of the state interfaces (rig frame, SI).

    ``t``: s, the implementation's time of the sample.  ``measured``: (7,) position m + unit quaternion
    (x, y, z, w), or None if no new sample.  ``currents``: (n_coils,) A actual.  ``true_pose`` (7,) and ``true_twist``
    (6,: velocity m/s, angular velocity rad/s, rig frame): None when unknown (real hardware).  ``events``:
    touchdowns since the last read, each (surface, t, (x, y, z)), t in the run's time (the ``t`` read was given).
    ``faults``: names of active device faults.
    """

    t: float
    measured: tuple[float, ...] | None
    currents: tuple[float, ...]
    true_pose: tuple[float, ...] | None = None
    true_twist: tuple[float, ...] | None = None
    events: list[tuple[str, float, tuple[float, float, float]]] = field(default_factory=list)
    faults: tuple[str, ...] = ()


class RigInterface(ABC):
    """One rig implementation (see the module docstring).  ``hardware_id`` names it on /diagnostics."""

    hardware_id = 'msbs_rig'
    #: the time modes it supports: an emulation can be stepped (lockstep); a device runs on its own clock
    modes: tuple[str, ...] = ('realtime',)
    #: coils the rig drives (the run's rig file); set by on_configure
    n_coils: int = N_COILS

    @abstractmethod
    def on_configure(self, config: dict[str, Any]) -> CallbackReturn: ...

    @abstractmethod
    def on_activate(self) -> CallbackReturn: ...

    @abstractmethod
    def read(self, t: float) -> Reading: ...

    @abstractmethod
    def write(self, t: float, commands: Sequence[float]) -> None: ...

    @abstractmethod
    def on_deactivate(self) -> CallbackReturn: ...

    @abstractmethod
    def currents(self) -> list[float]:
        """(n_coils,) A the coils carry now (what on_activate holds: command = state)."""

    def on_error(self, reason: str) -> CallbackReturn:
        """Default: deactivate (currents to zero).  Override for a device-specific safe state."""
        return self.on_deactivate()

    def on_cleanup(self) -> CallbackReturn:
        return CallbackReturn.SUCCESS

    # optional: external wrench on an emulated model (drag experiments); real hardware ignores it
    def set_external_wrench(self, wrench: Sequence[float], t_eff: float) -> None:  # noqa: B027 (optional hook)
        """External wrench (6,) N, N m effective from t_eff (s): only an emulation can apply one."""

    def status(self) -> dict[str, str]:
        """Extra values for /diagnostics (counters, link figures)."""
        return {}


class Lifecycle:
    """Drives a :class:`RigInterface` through its states; refuses calls that the current state does not allow."""

    def __init__(self, hw: RigInterface) -> None:
        self.hw = hw
        self.state = State.UNCONFIGURED
        self.error: str | None = None

    def _transition(self, name: str, allowed: tuple[State, ...], target: State, *args: Any) -> CallbackReturn:
        if self.state not in allowed:
            msg = f'{self.hw.hardware_id}: {name} in state {self.state.value}; allowed in {[s.value for s in allowed]}'
            raise LifecycleError(msg)
        result = getattr(self.hw, name)(*args)
        if result is CallbackReturn.SUCCESS:
            self.state = target
        elif result is CallbackReturn.ERROR:
            self.fail(f'{name} returned ERROR')
        return result

    def configure(self, config: dict[str, Any]) -> CallbackReturn:
        return self._transition('on_configure', (State.UNCONFIGURED,), State.INACTIVE, config)

    def activate(self) -> CallbackReturn:
        return self._transition('on_activate', (State.INACTIVE,), State.ACTIVE)

    def deactivate(self) -> CallbackReturn:
        return self._transition('on_deactivate', (State.ACTIVE,), State.INACTIVE)

    def cleanup(self) -> CallbackReturn:
        return self._transition('on_cleanup', (State.INACTIVE,), State.UNCONFIGURED)

    def fail(self, reason: str) -> CallbackReturn:
        """on_error from any state but finalized; ends unconfigured (the safe state)."""
        self.error = reason
        result = self.hw.on_error(reason) if self.state is not State.UNCONFIGURED else CallbackReturn.SUCCESS
        self.state = State.UNCONFIGURED
        return result

    def read(self, t: float) -> Reading:
        if self.state is not State.ACTIVE:
            raise LifecycleError(f'{self.hw.hardware_id}: read in state {self.state.value}; expected active')
        return self.hw.read(t)

    def write(self, t: float, commands: Sequence[float]) -> None:
        if self.state is not State.ACTIVE:
            raise LifecycleError(f'{self.hw.hardware_id}: write in state {self.state.value}; expected active')
        if len(commands) != self.hw.n_coils:
            raise LifecycleError(f'{self.hw.hardware_id}: write of {len(commands)} currents; expected '
                                 f'{self.hw.n_coils} (the rig\'s coils)')
        self.hw.write(t, commands)
