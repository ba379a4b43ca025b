"""The scene (:mod:`msbs_core.sim.scene`) as a matplotlib 3D picture: no viewer needed.

Each shape is drawn as lines (a cylinder: its two end circles and four generators; a wire box: its 12 edges; a
sphere: a marker; text: a label) whose artist carries ``gid = shape.name``, so the picture can be checked against
the rig file.  Axes in mm, rig frame (x along the flow, z up).  Agg backend.
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from msbs_core.components.rotation import quat_to_matrix
from msbs_core.sim.scene import Shape

MM = 1e3
#: points on a drawn circle
CIRCLE_POINTS = 48


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def cylinder_lines(shape: Shape) -> np.ndarray:
    """(N, 3) m: the two end circles and four generators of a cylinder shape, runs separated by NaN rows."""
    rot = quat_to_matrix(shape.orientation)
    r, h = shape.size[0] / 2.0, shape.size[2]
    phi = np.linspace(0.0, 2.0 * np.pi, CIRCLE_POINTS, endpoint=False)
    ring = np.stack([r * np.cos(phi), r * np.sin(phi), np.zeros_like(phi)], axis=1)
    ring = np.vstack([ring, ring[:1]])  # closed
    gap = np.full((1, 3), np.nan)
    runs = []
    for z in (-h / 2.0, h / 2.0):
        runs += [ring + [0.0, 0.0, z], gap]
    for j in range(0, CIRCLE_POINTS, CIRCLE_POINTS // 4):
        runs += [np.array([[*ring[j, :2], -h / 2.0], [*ring[j, :2], h / 2.0]]), gap]
    local = np.vstack(runs[:-1])
    return local @ rot.T + shape.position


def box_lines(shape: Shape) -> np.ndarray:
    """(N, 3) m: the 12 edges of a wire box shape, separated by NaN rows."""
    rot = quat_to_matrix(shape.orientation)
    h = shape.size / 2.0
    corners = [np.array([sx, sy, sz]) * h for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    runs = []
    for i, a in enumerate(corners):
        for b in corners[i + 1:]:
            if np.count_nonzero(a != b) == 1:
                runs += [np.array([a, b]), np.full((1, 3), np.nan)]
    return np.vstack(runs[:-1]) @ rot.T + shape.position


#: mm, half the side of the close-up cube around the model
CLOSE_UP = 80.0
CLOSE_UP_GROUPS = ('model', 'ghost', 'touchdowns')


def draw_scene(shapes: Sequence[Shape], title: str = '', labels: bool = True):
    """A figure of ``shapes``: the whole rig (left) and a close-up of the model (right); returns (figure, the
    rig's 3D axes, the close-up's 3D axes).  ``labels``: draw the text shapes."""
    plt = _pyplot()
    fig = plt.figure(figsize=(14, 7))
    rig_ax = fig.add_subplot(1, 2, 1, projection='3d')
    close_ax = fig.add_subplot(1, 2, 2, projection='3d')
    for ax, close in ((rig_ax, False), (close_ax, True)):
        for s in shapes:
            if not close or s.group in CLOSE_UP_GROUPS:  # 3D axes do not clip: the close-up draws the model only
                _draw(ax, s, labels)
        ax.set_xlabel('x (mm)')
        ax.set_ylabel('y (mm)')
        ax.set_zlabel('z (mm)')
        body = next((s for s in shapes if s.name == 'model_body'), None)
        centre = body.position * MM if close and body is not None else np.zeros(3)
        lim = CLOSE_UP if close else _limits(shapes)
        ax.set_xlim(centre[0] - lim, centre[0] + lim)
        ax.set_ylim(centre[1] - lim, centre[1] + lim)
        ax.set_zlim(centre[2] - lim, centre[2] + lim)
        ax.set_box_aspect((1, 1, 1))
        ghost = any(s.group == 'ghost' for s in shapes)
        ax.set_title(('close-up of the model' + (' (green: measured pose)' if ghost else '')) if close else 'rig',
                     fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig, rig_ax, close_ax


def _draw(ax, s: Shape, label: bool) -> None:
    color = s.color[:3]
    if s.kind in ('cylinder', 'wire_box'):
        pts = (cylinder_lines(s) if s.kind == 'cylinder' else box_lines(s)) * MM
        width = 2.5 if s.group == 'coils' else 1.2
        alpha = 0.5 if s.group == 'ghost' else 1.0
        if s.group == 'coils':
            color = tuple(0.85 * c for c in color)  # white (no current) stays visible on white
        ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], color=color, lw=width, alpha=alpha, gid=s.name)
    elif s.kind == 'sphere':
        p = s.position * MM
        ax.scatter([p[0]], [p[1]], [p[2]], color=[color], s=60, gid=s.name)
    elif s.kind == 'text' and label:
        p = s.position * MM
        ax.text(p[0], p[1], p[2], s.text, color=color, fontsize=7, gid=s.name)


def _limits(shapes: Sequence[Shape]) -> float:
    """mm: half the side of a cube holding every shape."""
    extent = max((float(np.max(np.abs(s.position)) + np.max(s.size) / 2.0) for s in shapes if s.kind != 'text'),
                 default=0.3)
    return extent * MM


def save_scene(shapes: Sequence[Shape], path: str | Path, title: str = '') -> Path:
    """Draw ``shapes`` and save the PNG at ``path``."""
    plt = _pyplot()
    fig, *_ = draw_scene(shapes, title)
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
