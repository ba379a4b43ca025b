"""Health on /diagnostics: one DiagnosticStatus per node, with counters and timing statistics as values.

:class:`NodeHealth` holds a node's level and message, named counters (messages received / rejected / late, steps,
...), and :class:`Window` statistics (period, latency); ``to_msg`` builds the DiagnosticArray.  Watchdogs and
fault counters add counters and call ``set_level``; the worst level set since the last publication
wins, so a short ERROR is not lost between two 1 Hz publications.
"""
from __future__ import annotations

from collections import Counter, deque

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from msbs_ros.conversions import ns_to_stamp

#: what the plant logs when it integrates its first period: the end of start-up (launch.cpu reads it)
FIRST_PERIOD = 'first period: the graph started'

#: levels are one-byte ``bytes`` in diagnostic_msgs (b'\\x00' OK ... b'\\x03' STALE); they compare in order
OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR,
                          DiagnosticStatus.STALE)
LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR', STALE: 'STALE'}


class Window:
    """The last ``size`` samples of a quantity (e.g. period error or latency in seconds) and their percentiles."""

    def __init__(self, size: int = 10_000) -> None:
        self._values: deque[float] = deque(maxlen=size)
        self.count = 0

    def add(self, value: float) -> None:
        self._values.append(float(value))
        self.count += 1

    def __len__(self) -> int:
        return len(self._values)

    def values(self) -> np.ndarray:
        return np.fromiter(self._values, dtype=float, count=len(self._values))

    def percentile(self, q: float) -> float:
        """q-th percentile (0..100) of the window; nan when empty."""
        return float(np.percentile(self.values(), q)) if self._values else float('nan')

    def summary(self, prefix: str, scale: float = 1.0, unit: str = '') -> dict[str, str]:
        """{prefix p50 [unit]: ..., prefix p99: ..., prefix max: ...} with values multiplied by ``scale``."""
        if not self._values:
            return {}
        v = self.values() * scale
        suffix = f' [{unit}]' if unit else ''
        return {f'{prefix} p50{suffix}': f'{np.percentile(v, 50):.6g}',
                f'{prefix} p99{suffix}': f'{np.percentile(v, 99):.6g}',
                f'{prefix} max{suffix}': f'{v.max():.6g}'}


class NodeHealth:
    """Level, message, counters and extra values of one node; ``to_msg`` -> DiagnosticArray."""

    def __init__(self, node_name: str, hardware_id: str = 'msbs_emulated_rig') -> None:
        self.name = node_name
        self.hardware_id = hardware_id
        self.counters: Counter[str] = Counter()
        self.values: dict[str, str] = {}
        self._level = OK
        self._message = 'starting'
        self._worst = OK
        self._worst_message = ''

    def count(self, key: str, n: int = 1) -> None:
        self.counters[key] += n

    def set_level(self, level: bytes, message: str) -> None:
        self._level, self._message = level, message
        if level > self._worst:
            self._worst, self._worst_message = level, message

    @property
    def level(self) -> bytes:
        return self._level

    @property
    def message(self) -> str:
        return self._message

    def status(self) -> DiagnosticStatus:
        level, message = self._level, self._message
        if self._worst > level:
            level, message = self._worst, f'{self._worst_message} (since last report; now: {self._message})'
        values = [KeyValue(key=k, value=str(v)) for k, v in sorted(self.counters.items())]
        values += [KeyValue(key=k, value=str(v)) for k, v in self.values.items()]
        return DiagnosticStatus(level=level, name=f'{self.name}: health', message=message,
                                hardware_id=self.hardware_id, values=values)

    def to_msg(self, stamp_ns: int) -> DiagnosticArray:
        msg = DiagnosticArray(status=[self.status()])
        msg.header.stamp = ns_to_stamp(stamp_ns)
        self._worst, self._worst_message = self._level, self._message  # the level now, with its own reason
        return msg


def status_values(status: DiagnosticStatus) -> dict[str, str]:
    """KeyValue list -> dict (for tests and tools that read /diagnostics)."""
    return {kv.key: kv.value for kv in status.values}
