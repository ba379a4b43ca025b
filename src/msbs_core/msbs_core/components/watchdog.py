"""The amplifier's command watchdog: no command for ``timeout`` -> ramp every current command to zero.

Pure Python (no ROS), shared by the amplifier node, the emulated rig and the device emulator, so the three
behave alike.  Time is whatever clock the caller uses (wall clock in realtime, simulated time in lockstep), in
seconds.  The ramp is linear from the last command to zero over ``ramp_time`` (0: drop at once), so the coils do
not see a current step (a real amplifier's inductive load would answer a step with a voltage spike).
"""
from __future__ import annotations

import math
from collections.abc import Sequence


class CommandWatchdog:
    """Args: timeout: s without a command before tripping (> 0).  ramp_time: s from the held command to zero."""

    def __init__(self, timeout: float, ramp_time: float) -> None:
        if not (math.isfinite(timeout) and timeout > 0 and math.isfinite(ramp_time) and ramp_time >= 0):
            msg = f'watchdog: timeout must be > 0 and ramp_time >= 0 (s), got {timeout}, {ramp_time}'
            raise ValueError(msg)
        self.timeout = float(timeout)
        self.ramp_time = float(ramp_time)
        self.last_feed: float | None = None
        self._held: list[float] = []
        self.tripped_at: float | None = None  #: time the watchdog tripped (None: not tripped)
        self.zero_at: float | None = None  #: time the ramp reached zero
        self.trips = 0

    def feed(self, t: float, commands: Sequence[float]) -> None:
        """A command arrived at t: the watchdog re-arms and holds it."""
        self.last_feed = float(t)
        self._held = [float(v) for v in commands]
        self.tripped_at = None
        self.zero_at = None

    def expired(self, t: float) -> bool:
        return self.last_feed is not None and t - self.last_feed > self.timeout

    def deadline(self) -> float | None:
        """The time the watchdog trips if no command comes (None before the first command)."""
        return None if self.last_feed is None else self.last_feed + self.timeout

    def output(self, t: float) -> list[float]:
        """The commands to apply at t: the held command before the trip, then the ramp to zero."""
        if not self.expired(t):
            return list(self._held)
        if self.tripped_at is None:
            self.tripped_at = self.last_feed + self.timeout
            self.trips += 1
        into = t - self.tripped_at
        frac = 0.0 if self.ramp_time == 0 else max(0.0, 1.0 - into / self.ramp_time)
        if frac == 0.0 and self.zero_at is None:
            self.zero_at = t
        return [v * frac for v in self._held]

    @property
    def ramping(self) -> bool:
        return self.tripped_at is not None and self.zero_at is None
