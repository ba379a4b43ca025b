"""Coil amplifiers: the paper's "actuator delay and operating range" (section 3.4), one channel per coil.

Per coil and control period k (dt):

    u_sat = clip(u_{k - n}, -limit, +limit)          transport delay of n whole periods, current limit
    i_k   = a * i_{k-1} + (1 - a) * u_sat           exact ZOH discretisation of tau di/dt = u - i, a = exp(-dt/tau)

With a supply voltage limit V (the rig file's ``supply_voltage``; coil resistance R and inductance L) the coil
obeys ``L di/dt = v - R i`` with |v| <= V: over one period at full voltage the current can reach at most
``i_max = V/R + (i_{k-1} - V/R) c`` and at least ``i_min = -V/R + (i_{k-1} + V/R) c``, c = exp(-dt R / L) (R = 0:
``i_{k-1} +- V dt / L``), and ``i_k`` is clipped to [i_min, i_max].  The voltage held over the period is then
``v_k = R (i_k - c i_{k-1}) / (1 - c)`` (:func:`coil_voltages`).  Without a voltage limit the code path is the
plain one above.

``i_k`` is the current held over [t_k, t_k + dt).  Clipping the reference keeps |i| <= limit, since i is a
convex combination of clipped references.  tau is the effective current lag: the paper's 255-turn, 160 mm coil
has L/R of about 7.6 ms (14.9 mH over 1.95 ohm, ``config/paper_rig.yaml``), but a current-controlled amplifier
(voltage forcing on a current loop) cuts it by its loop gain; the default ``config/sim.yaml`` value is 1 ms
(``amplifier.tau: null`` takes the coils' largest L/R).  tau = 0 means no lag.
"""
from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence

import numpy as np

from msbs_core.errors import InputError

N_COILS = 8  #: the paper's rig (the default)


def _decay(dt: float, resistance: np.ndarray, inductance: np.ndarray) -> np.ndarray:
    """c = exp(-dt R / L) per coil."""
    return np.exp(-dt * np.asarray(resistance, float) / np.asarray(inductance, float))


def coil_voltages(currents: np.ndarray, dt: float, resistance: np.ndarray, inductance: np.ndarray) -> np.ndarray:
    """Voltage (K, n) V held over each period that takes each coil from its previous current to ``currents``
    (K, n) A (the first period from 0): ``v_k = R (i_k - c i_{k-1}) / (1 - c)``, R = 0: ``L (i_k - i_{k-1}) / dt``."""
    i = np.asarray(currents, float)
    prev = np.vstack([np.zeros((1, i.shape[1])), i[:-1]])
    r = np.asarray(resistance, float)
    ell = np.asarray(inductance, float)
    c = _decay(dt, r, ell)
    with np.errstate(divide='ignore', invalid='ignore'):
        v = np.where(r > 0, r * (i - c * prev) / (1.0 - c), ell * (i - prev) / dt)
    return v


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
    """One current amplifier per coil (see the module docstring).

    Args:
        dt: s, control period.  delay: s, transport delay (rounded to whole periods).
        tau: s, first-order current lag.  limit: A, current limit (same for every coil).
        n_coils: channels.  voltage_limit: V, supply limit (None: none); then ``resistance`` (ohm) and
        ``inductance`` (H), each (n_coils,), are needed.
    """

    limit = CurrentLimit()

    def __init__(self, dt: float, delay: float, tau: float, limit: float, n_coils: int = N_COILS,
                 voltage_limit: float | None = None, resistance=None, inductance=None) -> None:
        for name, value in (('dt', dt), ('delay', delay), ('tau', tau)):
            if not math.isfinite(value) or value < 0 or (name == 'dt' and value == 0):
                raise InputError(f'amplifier {name}: expected a finite value > 0 (>= 0 for delay, tau), got {value}')
        if not (isinstance(n_coils, int) and n_coils >= 1):
            raise InputError(f'amplifier n_coils: expected an integer >= 1, got {n_coils!r}')
        self.dt, self.delay, self.tau = float(dt), float(delay), float(tau)
        self.n_coils = n_coils
        self.limit = limit
        self.delay_periods = round(self.delay / self.dt)
        self.a = math.exp(-self.dt / self.tau) if self.tau > 0 else 0.0
        self.voltage_limit = None if voltage_limit is None else float(voltage_limit)
        if self.voltage_limit is not None:
            r = np.asarray(resistance, float).reshape(n_coils) if resistance is not None else None
            ell = np.asarray(inductance, float).reshape(n_coils) if inductance is not None else None
            if (not self.voltage_limit > 0 or r is None or ell is None or not np.all(np.isfinite(r))
                    or not np.all(r >= 0) or not np.all(ell > 0)):
                raise InputError('amplifier voltage_limit: expected a limit > 0 V with each coil\'s resistance >= 0 '
                                 'ohm and inductance > 0 H')
            c = _decay(self.dt, r, ell)
            reach = np.where(r > 0, self.voltage_limit / np.where(r > 0, r, 1.0) * (1.0 - c),
                             self.voltage_limit * self.dt / ell)
            self._vc = tuple(float(v) for v in c)  # current kept over a period at zero volts
            self._vreach = tuple(float(v) for v in reach)  # current a full-voltage period adds to that
        #: (n_coils,) the current kept over a period at zero volts, per ampere (empty without a voltage limit)
        self.voltage_decay: tuple[float, ...] = self._vc if self.voltage_limit is not None else ()
        #: (n_coils,) A the current a full-voltage period adds to that (empty without a voltage limit)
        self.voltage_reach: tuple[float, ...] = self._vreach if self.voltage_limit is not None else ()
        self.reset()

    def reset(self, currents: Sequence[float] | None = None) -> None:
        """Zero currents and a zero-filled delay line; with ``currents`` (n_coils,) A, those flowing and filling it
        (an amplifier that has held them for a while)."""
        i = (0.0,) * self.n_coils if currents is None else tuple(float(v) for v in currents)
        if len(i) != self.n_coils:
            raise InputError(f'amplifier reset: {len(i)} currents; expected {self.n_coils}')
        self._i = list(i)
        self._line: deque[tuple[float, ...]] = deque([i] * self.delay_periods)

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
        """Put the current commands (n_coils,) A of the next period into the delay line (no output)."""
        self._line.append(commands)

    @property
    def known_ahead(self) -> int:
        """How many coming periods' currents :meth:`advance` can give without a further command."""
        return len(self._line)

    def advance(self) -> list[float]:
        """The currents (n_coils,) A of the next period from the oldest command in the delay line (IndexError if
        empty); together with :meth:`push` the same sequence as :meth:`step_list`."""
        u = self._line.popleft()
        lim = self.limit
        a, b, nlim = self.a, 1.0 - self.a, -lim
        i = [a * ii + b * (lim if uu > lim else (nlim if uu < nlim else uu)) for ii, uu in zip(self._i, u)]  # noqa: FURB136 (no call)
        if self.voltage_limit is not None:
            out = []
            for want, old, c, reach in zip(i, self._i, self._vc, self._vreach, strict=True):
                kept = c * old
                out.append(min(max(want, kept - reach), kept + reach))
            i = out
        self._i = i
        return i

    def step(self, commands: np.ndarray) -> np.ndarray:
        """Current commands (n_coils,) A -> coil currents (n_coils,) A held over the coming period."""
        c = np.asarray(commands, dtype=float).reshape(self.n_coils)
        if not np.all(np.isfinite(c)):
            raise InputError(f'amplifier commands: expected {self.n_coils} finite currents, got {c.tolist()}')
        return np.array(self.step_list(c.tolist()))
