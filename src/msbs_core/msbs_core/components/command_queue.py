"""Time-stamped commands (the plant's external wrench, every control law's setpoint), applied when due."""
from __future__ import annotations

import bisect
import math
from typing import Any

from msbs_core.errors import InputError

#: s, a command is due at step time t when its effective time is <= t + DUE_TOLERANCE (float noise of k * dt)
DUE_TOLERANCE = 1e-9


class CommandQueue:
    """Commands in effective-time order, ties in arrival order; :meth:`pop_due` applies those due at t.

    Args:
        name: what the commands are (in error messages), e.g. 'setpoint'.
    """

    def __init__(self, name: str) -> None:
        self.name = name
        self._items: list[tuple[float, int, Any]] = []
        self._seq = 0

    def push(self, value: Any, effective_time: float = 0.0) -> None:
        """Queue ``value`` effective from ``effective_time`` (s); InputError if the time is not finite."""
        if not math.isfinite(effective_time):
            raise InputError(f'{self.name} effective_time: expected a finite time, got {effective_time}')
        bisect.insort(self._items, (float(effective_time), self._seq, value), key=lambda item: item[:2])
        self._seq += 1

    def pop_due(self, t: float) -> Any | None:
        """Remove every command due at step time t (s); returns the one that wins (the last due), or None."""
        items = self._items
        if not items or items[0][0] > t + DUE_TOLERANCE:
            return None
        n = 1
        while n < len(items) and items[n][0] <= t + DUE_TOLERANCE:
            n += 1
        value = items[n - 1][2]
        del items[:n]
        return value

    def clear(self) -> None:
        """Drop every queued command."""
        self._items.clear()

    def __len__(self) -> int:
        return len(self._items)
