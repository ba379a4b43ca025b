"""The model's operating range: the pose half-widths about the operating point beyond which the model is lost.

A touchdown is one way to lose the model; a model that turns over, or drifts far off its operating point without
its centre of mass reaching a wall, is lost too.  The half-widths come from the rig file
(``rig.model.operating_range``: ``position`` (3,) m and ``attitude`` (3,) rad, about the operating pose6).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from msbs_core import units


@dataclass(frozen=True)
class Excursion:
    """The model left its operating range: pose coordinate ``dof`` (0..5) was ``value`` (m or rad, absolute)
    against the operating point ``centre`` +- ``limit`` at time ``t`` (s)."""

    dof: int
    value: float
    centre: float
    limit: float
    t: float

    def describe(self) -> str:
        """One line in display units: 'roll = 34.4 deg, beyond 0.0 +- 30.0 deg (operating range) at t = 0.001 s'."""
        scale, unit = units.POSE_DISPLAY_SCALE[self.dof], units.POSE_DISPLAY_UNITS[self.dof]
        return (f'{units.POSE_NAMES[self.dof]} = {self.value * scale:.1f} {unit}, beyond {self.centre * scale:.1f} '
                f'+- {self.limit * scale:.1f} {unit} (operating range) at t = {self.t:.3f} s')


class OperatingRange:
    """``check(t, pose6)``: the first coordinate outside ``centre +- half_widths``, or None.

    Args:
        centre: (6,) m, rad, the operating pose (the model's equilibrium).
        half_widths: (6,) m, rad, positive.
    """

    def __init__(self, centre, half_widths) -> None:
        self.centre = np.asarray(centre, dtype=float).reshape(6)
        self.half_widths = np.asarray(half_widths, dtype=float).reshape(6)
        self._lo = tuple(float(v) for v in self.centre - self.half_widths)
        self._hi = tuple(float(v) for v in self.centre + self.half_widths)

    def check(self, t: float, pose6) -> Excursion | None:
        """The excursion of ``pose6`` (6,) m, rad at time ``t`` s (a NaN coordinate counts as outside)."""
        for i, v in enumerate(pose6):
            v = float(v)
            if not self._lo[i] <= v <= self._hi[i]:
                return Excursion(i, v, float(self.centre[i]), float(self.half_widths[i]), t)
        return None
