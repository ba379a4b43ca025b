"""The rig as primitive shapes for a viewer: test section, coils, large magnets, the model and its magnets.

Everything in the rig frame ``msbs_rig``, SI.  A :class:`Shape` is what RViz/Foxglove markers and the matplotlib
picture both draw: a cylinder's axis is its local z (RViz's CYLINDER), so ``orientation`` turns local z onto the
coil's or magnet's axis.  Geometry comes from the rig file (coil centres, axes, radii; magnets' centres, axes,
diameters, thicknesses) and the run configuration's ``plant.body`` (the model as a solid cylinder along body x).
Coils are coloured by their current: red positive, blue negative, full colour at the current limit.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from msbs_core.components.rotation import quat_multiply, quat_to_matrix
from msbs_core.rig.rig_file import RigSpec

#: m, the drawn axial height of a coil winding (the rig file gives the mean radius only)
COIL_HEIGHT = 0.02
#: m, height of a label's letters
TEXT_HEIGHT = 0.015
#: m, diameter of a touchdown marker
TOUCHDOWN_SIZE = 0.012

Color = tuple[float, float, float, float]

SECTION_COLOR: Color = (0.6, 0.6, 0.6, 0.6)
MAGNET_COLOR: Color = (0.45, 0.45, 0.5, 0.9)
BODY_COLOR: Color = (0.85, 0.75, 0.3, 0.45)
MODEL_MAGNET_COLOR: Color = (0.3, 0.3, 0.35, 1.0)
GHOST_COLOR: Color = (0.2, 0.8, 0.3, 0.25)
TOUCHDOWN_COLOR: Color = (1.0, 0.0, 0.0, 1.0)
TEXT_COLOR: Color = (0.1, 0.1, 0.1, 1.0)


@dataclass(frozen=True)
class Shape:
    """One primitive.  ``kind``: 'cylinder' (size = diameter, diameter, height along local z), 'wire_box' (size =
    full edge lengths, drawn as its 12 edges), 'sphere' (size = diameters), 'text' (size[2] = letter height)."""

    name: str  #: unique within a scene: 'coil0', 'pm_top', 'model_body', 'ghost_nd_front', 'touchdown0', ...
    kind: str
    group: str  #: 'section' | 'coils' | 'magnets' | 'model' | 'ghost' | 'labels' | 'touchdowns'
    position: np.ndarray  #: (3,) m, rig frame
    orientation: np.ndarray  #: (4,) unit quaternion [x, y, z, w], local -> rig
    size: np.ndarray  #: (3,) m
    color: Color  #: r, g, b, alpha in [0, 1]
    text: str = ''


def quat_z_to(axis: np.ndarray) -> np.ndarray:
    """The shortest rotation [x, y, z, w] taking the unit z axis onto ``axis`` (3,)."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    if a[2] < 0:  # via a half turn about x, so 1 + cos stays far from 0 (no cancellation near -z)
        return quat_multiply(np.array([1.0, 0.0, 0.0, 0.0]), quat_z_to(np.array([a[0], -a[1], -a[2]])))
    q = np.array([-a[1], a[0], 0.0, 1.0 + a[2]])  # (z x a, 1 + z . a)
    return q / np.linalg.norm(q)


def current_color(current: float, limit: float) -> Color:
    """Red for positive, blue for negative current, white at zero, full colour at |current| >= ``limit`` (A)."""
    c = float(np.clip(current / limit, -1.0, 1.0)) if limit > 0 else 0.0
    fade = 1.0 - abs(c)
    return (1.0, fade, fade, 0.8) if c >= 0 else (fade, fade, 1.0, 0.8)


_Z = np.array([0.0, 0.0, 1.0])
_IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])
_Z_TO_X = quat_z_to(np.array([1.0, 0.0, 0.0]))


class SceneBuilder:
    """Shapes of one rig.  ``body_radius``, ``body_length``: m, the model as a cylinder along body x;
    ``current_limit``: A, the current drawn in full colour."""

    def __init__(self, rig: RigSpec, body_radius: float, body_length: float, current_limit: float) -> None:
        self.rig = rig
        self.body_radius, self.body_length = float(body_radius), float(body_length)
        self.current_limit = float(current_limit)
        self._static = self.static()
        self._coil_axes = [quat_z_to(c.axis) for c in rig.coils]
        self._magnet_axes = [quat_z_to(m.axis) for m in rig.model_magnets]

    # -- the rig ---------------------------------------------------------------------------------------------
    def static(self) -> list[Shape]:
        """The test section and the large magnets."""
        out = []
        half = self.rig.test_section
        keys = ('half_length_x', 'half_width_y', 'half_height_z')
        if all(k in half for k in keys):
            out.append(Shape('test_section', 'wire_box', 'section', np.zeros(3), _IDENTITY.copy(),
                             np.array([2.0 * half[k] for k in keys]), SECTION_COLOR))
        for m in self.rig.magnets:
            out.append(Shape(m.name, 'cylinder', 'magnets', np.array(m.center, dtype=float), quat_z_to(m.axis),
                             np.array([m.outer_diameter, m.outer_diameter, m.thickness]), MAGNET_COLOR))
        return out

    def coils(self, currents: Sequence[float] | None) -> list[Shape]:
        """Every coil on its axis with its mean radius, coloured by its current (A; None: uncoloured), and a
        label with the current beside it."""
        out = []
        for i, c in enumerate(self.rig.coils):
            amps = None if currents is None else float(currents[i])
            color = (0.7, 0.7, 0.7, 0.5) if amps is None else current_color(amps, self.current_limit)
            center = np.array(c.center, dtype=float)
            out.append(Shape(c.name, 'cylinder', 'coils', center, self._coil_axes[i],
                             np.array([2.0 * c.radius, 2.0 * c.radius, COIL_HEIGHT]), color))
            label = c.name if amps is None else f'{c.name} {amps:+.2f} A'
            out.append(Shape(f'{c.name}_label', 'text', 'labels', center + c.radius * _outward(center),
                             _IDENTITY.copy(), np.array([0.0, 0.0, TEXT_HEIGHT]), TEXT_COLOR, label))
        return out

    def legend(self) -> Shape:
        """The colour scale of the coils, as text above the rig."""
        top = max((float(c.center[2]) for c in self.rig.coils), default=0.0) + 0.08
        return Shape('legend', 'text', 'labels', np.array([0.0, 0.0, top]), _IDENTITY.copy(),
                     np.array([0.0, 0.0, 1.5 * TEXT_HEIGHT]), TEXT_COLOR,
                     f'coil current: red +, blue -, white 0; full colour at +-{self.current_limit:g} A')

    # -- the model -------------------------------------------------------------------------------------------
    def model(self, position: Sequence[float], quaternion: Sequence[float], ghost: bool = False) -> list[Shape]:
        """The body and its magnets at ``position`` (3,) m and attitude ``quaternion`` (4,) [x, y, z, w] (body ->
        rig); ``ghost``: the measured pose, translucent, names prefixed 'ghost_'."""
        p = np.asarray(position, dtype=float)
        q = np.asarray(quaternion, dtype=float)
        q = q / np.linalg.norm(q)
        rot = quat_to_matrix(q)
        prefix, group = ('ghost_', 'ghost') if ghost else ('model_', 'model')
        d = 2.0 * self.body_radius
        out = [Shape(f'{prefix}body', 'cylinder', group, p.copy(), quat_multiply(q, _Z_TO_X),
                     np.array([d, d, self.body_length]), GHOST_COLOR if ghost else BODY_COLOR)]
        for m, axis in zip(self.rig.model_magnets, self._magnet_axes, strict=True):
            out.append(Shape(f'{prefix}{m.name}', 'cylinder', group, p + rot @ np.asarray(m.center, dtype=float),
                             quat_multiply(q, axis),
                             np.array([m.outer_diameter, m.outer_diameter, m.thickness]),
                             GHOST_COLOR if ghost else MODEL_MAGNET_COLOR))
        return out

    def touchdown(self, index: int, position: Sequence[float], surface: str, t: float) -> list[Shape]:
        """A red sphere where the model's centre was at touchdown ``index`` (m), labelled with surface and time."""
        p = np.asarray(position, dtype=float)
        return [Shape(f'touchdown{index}', 'sphere', 'touchdowns', p.copy(), _IDENTITY.copy(),
                      np.full(3, TOUCHDOWN_SIZE), TOUCHDOWN_COLOR),
                Shape(f'touchdown{index}_label', 'text', 'touchdowns', p + np.array([0.0, 0.0, 0.02]),
                      _IDENTITY.copy(), np.array([0.0, 0.0, TEXT_HEIGHT]), TOUCHDOWN_COLOR,
                      f'touchdown on the {surface} at t = {t:.3f} s')]

    def frame(self, true_pose: Sequence[float], measured_pose: Sequence[float] | None = None,
              currents: Sequence[float] | None = None,
              touchdowns: Sequence[tuple[Sequence[float], str, float]] = ()) -> list[Shape]:
        """The whole scene: poses are (7,) [x, y, z, qx, qy, qz, qw] (m, unit quaternion body -> rig);
        ``touchdowns``: (position (3,) m, surface, t s) of each touchdown so far."""
        tp = np.asarray(true_pose, dtype=float)
        out = [*self._static, *self.coils(currents), self.legend(), *self.model(tp[:3], tp[3:7])]
        if measured_pose is not None:
            mp = np.asarray(measured_pose, dtype=float)
            out += self.model(mp[:3], mp[3:7], ghost=True)
        for i, (pos, surface, t) in enumerate(touchdowns):
            out += self.touchdown(i, pos, surface, t)
        return out


def _outward(center: np.ndarray) -> np.ndarray:
    """Unit vector from the rig's vertical axis out through ``center`` (z for a centre on the axis)."""
    r = np.array([center[0], center[1], 0.0])
    n = np.linalg.norm(r)
    return r / n if n > 1e-9 else _Z


def scene_builder(cfg) -> SceneBuilder:
    """The scene of a run configuration: its rig file, ``plant.body`` and current limit."""
    from msbs_core.sim.builders import current_limit, rig_spec

    body = cfg['plant']['body']
    return SceneBuilder(rig_spec(cfg), float(body['radius']), float(body['length']), current_limit(cfg))
