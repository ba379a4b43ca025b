"""Laser displacement sensors, reduced to a pose measurement: noise, quantisation, latency, sample rate.

One sample: ``y = quantise(pose + noise)`` on (x, y, z, roll, pitch, yaw), taken at every sample instant and
returned ``latency`` later, encoded as position (3,) m + unit quaternion (4,) [x, y, z, w] as a message carries
it.  Where the default noise figures come from, the encoding and the pipelining: ``src/msbs_core/docs/sensor.md``.
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np

from msbs_core.components.rotation import quat_from_rpy_s
from msbs_core.errors import InputError

#: samples of noise drawn per generator call (part of the stream: the same seed gives the same samples)
NOISE_BLOCK = 4096
_NOT_KNOWN = object()


def noise_block(rng: np.random.Generator, noise_std: np.ndarray) -> np.ndarray:
    """The next :data:`NOISE_BLOCK` x 6 noise samples (m, rad) of ``rng`` for the 1-sigma ``noise_std`` (6,)."""
    return rng.standard_normal((NOISE_BLOCK, 6)) * noise_std


class LaserSensor:
    """Pose sensor (``docs/sensor.md``).

    Args:
        rate: Hz, samples per second (a sample is due at the first control step at or after each sample time).
        noise_std: (6,) 1-sigma noise per axis, m and rad.
        resolution: (6,) quantisation step per axis (0 = none), m and rad.
        latency: s, delay from reading to output.
        seed: int or numpy SeedSequence for this sensor's generator.
    """

    def __init__(self, rate: float, noise_std: np.ndarray, resolution: np.ndarray, latency: float,
                 seed: int | np.random.SeedSequence | None = 0) -> None:
        if not (math.isfinite(rate) and rate > 0):
            raise InputError(f'sensor rate: expected a positive number of Hz, got {rate}')
        if not (math.isfinite(latency) and latency >= 0):
            raise InputError(f'sensor latency: expected >= 0 s, got {latency}')
        self.rate = float(rate)
        self.noise_std = np.asarray(noise_std, dtype=float).reshape(6)
        self.resolution = np.asarray(resolution, dtype=float).reshape(6)
        if np.any(self.noise_std < 0) or np.any(self.resolution < 0):
            raise InputError('sensor noise_std and resolution: expected values >= 0')
        self.latency = float(latency)
        self.delay_samples = round(self.latency * self.rate)
        self._std = tuple(float(v) for v in self.noise_std)
        self._res = tuple(float(v) for v in self.resolution)
        self.reset(seed)

    def reset(self, seed: int | np.random.SeedSequence | None = None) -> None:
        """Restart the noise stream (``seed`` None keeps the previous seed) and empty the latency buffer."""
        if seed is not None:
            self._seed = seed
        self.rng = np.random.default_rng(self._seed)
        self._noise: list[tuple[float, ...]] = []
        self._noise_i = 0
        self._buffer: deque[tuple[float, ...]] = deque()
        self._next_sample_index = 0

    def _next_noise(self) -> tuple[float, ...]:
        if self._noise_i >= len(self._noise):
            self._noise = [tuple(row) for row in noise_block(self.rng, self.noise_std).tolist()]
            self._noise_i = 0
        n = self._noise[self._noise_i]
        self._noise_i += 1
        return n

    def due(self, t: float) -> bool:
        """Whether a sample is due at the control step at time t (s)."""
        return t + 1e-9 >= self._next_sample_index / self.rate

    def sample_tuple(self, t: float, pose: tuple[float, ...]) -> tuple[float, ...] | None:
        """:meth:`sample` on tuples of floats (hot loop): true pose6 in, measured pose7 out (or None)."""
        if t + 1e-9 < self._next_sample_index / self.rate:
            return None
        self._next_sample_index += 1
        n = self._next_noise()
        r0, r1, r2, r3, r4, r5 = self._res
        e0, e1, e2, e3, e4, e5 = n
        p0, p1, p2, p3, p4, p5 = pose
        # quantise(pose + noise) per axis; resolution 0 means none
        y = (p0 + e0 if r0 == 0.0 else round((p0 + e0) / r0) * r0,
             p1 + e1 if r1 == 0.0 else round((p1 + e1) / r1) * r1,
             p2 + e2 if r2 == 0.0 else round((p2 + e2) / r2) * r2,
             *quat_from_rpy_s(p3 + e3 if r3 == 0.0 else round((p3 + e3) / r3) * r3,
                               p4 + e4 if r4 == 0.0 else round((p4 + e4) / r4) * r4,
                               p5 + e5 if r5 == 0.0 else round((p5 + e5) / r5) * r5))
        buf = self._buffer
        if not buf:
            buf.extend([y] * self.delay_samples)
        buf.append(y)
        return buf.popleft()

    def peek(self, t: float):
        """The output :meth:`sample_tuple` will return at time t (s) if it is already known, else ``NOT_KNOWN``.

        Known when no sample is due at t (then None) or when the latency is at least one sample and the first
        reading has been taken (then the oldest reading in the latency buffer, whatever pose is given at t).
        Call it only for the next control step after the last :meth:`sample_tuple`.
        """
        if not self.due(t):
            return None
        if self.delay_samples >= 1 and self._buffer:
            return self._buffer[0]
        return _NOT_KNOWN

    def sample(self, t: float, pose: np.ndarray) -> np.ndarray | None:
        """Measured pose due at time t (s) for the true pose (6,) x, y, z (m), roll, pitch, yaw (rad).

        Returns the measurement as a message carries it: (7,) position (m) and unit quaternion [x, y, z, w]
        (``docs/sensor.md``), or None when no sample is due.
        """
        y = self.sample_tuple(t, tuple(float(v) for v in np.asarray(pose, dtype=float).reshape(6)))
        return None if y is None else np.array(y)


#: :meth:`LaserSensor.peek`'s "not known yet"
NOT_KNOWN = _NOT_KNOWN
