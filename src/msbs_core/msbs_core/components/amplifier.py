"""Coil amplifiers: the paper's "actuator delay and operating range" (section 3.4), one channel per coil.

Per coil and control period k (dt):

    u_sat = clip(u_{k - n}, -limit, +limit)          transport delay of n whole periods, current limit
    i_k   = a * i_{k-1} + (1 - a) * u_sat           exact ZOH discretisation of tau di/dt = u - i, a = exp(-dt/tau)

``i_k`` is the current held over [t_k, t_k + dt).  Clipping the reference keeps |i| <= limit, since i is a
convex combination of clipped references.  tau is the effective current lag: a 255-turn, 160 mm coil has
L/R of a few ms (about 13 mH over 2.3 ohm, 6 ms), but a current-controlled amplifier (voltage forcing on a
current loop) cuts it by its loop gain; the default ``config/sim.yaml`` value is 1 ms.  tau = 0 means no lag.
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np

from msbs_core.errors import InputError

N_COILS = 8


class CurrentLimit:
    """A per-coil current limit attribute, A: > 0 (inf: none), settable at run time, checked on every set (the
    amplifier's and the allocator's, both from the rig file's ``max_current`` through the builders)."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.slot = f'{name}_value'

    def __get__(self, obj, owner=None):
        return self if obj is None else obj.__dict__[self.slot]

    def __set__(self, obj, value: float) -> None:
        if not value > 0:  # also refuses NaN
            raise InputError(f'{type(obj).__name__} current limit: expected a value > 0 A, got {value}')
        obj.__dict__[self.slot] = float(value)


class Amplifier:
    """Eight current amplifiers (see the module docstring).

    Args:
        dt: s, control period.  delay: s, transport delay (rounded to whole periods).
        tau: s, first-order current lag.  limit: A, current limit (same for every coil).
    """

    limit = CurrentLimit()

    def __init__(self, dt: float, delay: float, tau: float, limit: float) -> None:
        for name, value in (('dt', dt), ('delay', delay), ('tau', tau)):
            if not math.isfinite(value) or value < 0 or (name == 'dt' and value == 0):
                raise InputError(f'amplifier {name}: expected a finite value > 0 (>= 0 for delay, tau), got {value}')
        self.dt, self.delay, self.tau = float(dt), float(delay), float(tau)
        self.limit = limit
        self.delay_periods = round(self.delay / self.dt)
        self.a = math.exp(-self.dt / self.tau) if self.tau > 0 else 0.0
        self.reset()

    def reset(self) -> None:
        """Zero currents, an empty (zero-filled) delay line."""
        self._i = [0.0] * N_COILS
        self._line: deque[tuple[float, ...]] = deque([(0.0,) * N_COILS] * self.delay_periods)

    @property
    def currents(self) -> np.ndarray:
        return np.array(self._i)

    def step_list(self, commands: list[float]) -> list[float]:
        """:meth:`step` on lists of floats (hot loop): :meth:`push` then :meth:`advance`."""
        self._line.append(commands)
        return self.advance()

    # -- pipelining: with a transport delay of n >= 1 periods, the currents of the next n periods are known
    #    before their commands arrive (a ROS node can publish them early); step_list = push + advance
    def push(self, commands: list[float]) -> None:
        """Put the current commands (8,) A of the next period into the delay line (no output)."""
        self._line.append(commands)

    @property
    def known_ahead(self) -> int:
        """How many coming periods' currents :meth:`advance` can give without a further command."""
        return len(self._line)

    def advance(self) -> list[float]:
        """The currents (8,) A of the next period from the oldest command in the delay line (IndexError if
        empty); together with :meth:`push` the same sequence as :meth:`step_list`."""
        u = self._line.popleft()
        lim = self.limit
        a, b, nlim = self.a, 1.0 - self.a, -lim
        i = [a * ii + b * (lim if uu > lim else (nlim if uu < nlim else uu)) for ii, uu in zip(self._i, u)]  # noqa: FURB136 (no call)
        self._i = i
        return i

    def step(self, commands: np.ndarray) -> np.ndarray:
        """Current commands (8,) A -> coil currents (8,) A held over the coming period."""
        c = np.asarray(commands, dtype=float).reshape(N_COILS)
        if not np.all(np.isfinite(c)):
            raise InputError(f'amplifier commands: expected 8 finite currents, got {c.tolist()}')
        return np.array(self.step_list(c.tolist()))
