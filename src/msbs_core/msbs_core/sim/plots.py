"""PNG plots in the style of the paper's Fig. 14 (six panels, demand vs response) and Fig. 15 (mean control
commands vs drag).  matplotlib with the Agg backend (no display needed); axes in mm and degrees, as the paper.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from msbs_core import units
from msbs_core.sim.simulation import Trajectory

_LABELS = ('X (mm)', 'Y (mm)', 'Z (mm)', r'$\theta_X$ (deg)', r'$\theta_Y$ (deg)', r'$\theta_Z$ (deg)')
_SCALE = units.POSE_DISPLAY_SCALE


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _save(plt, fig, title: str, path: str | Path) -> Path:
    fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_step(traj: Trajectory, path: str | Path, rmse: dict | None = None, title: str = '') -> Path:
    """Fig. 14 style: per DOF, the demand and the response (true pose), relative to the equilibrium."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 2, figsize=(10, 8), sharex=True)
    eq = traj.setpoint[0]
    for j, ax in enumerate(axes.T.ravel()):
        s = _SCALE[j]
        ax.plot(traj.t, (traj.setpoint[:, j] - eq[j]) * s, 'k--', lw=1.0, label='demand')
        ax.plot(traj.t, (traj.pose[:, j] - eq[j]) * s, 'b-', lw=0.8, label='response')
        ax.set_ylabel(_LABELS[j])
        ax.grid(True, alpha=0.3)
        if rmse is not None:
            name = units.POSE_NAMES[j]
            ax.set_title(f'RMSE {rmse[name] * s:.4f} {units.POSE_DISPLAY_UNITS[j]}', fontsize=9)
    axes[0, 0].legend(loc='upper right', fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel('time (s)')
    return _save(plt, fig, title or 'Step response of 6-DOF control (cf. paper Fig. 14)', path)


def plot_drag(rows: list[dict], path: str | Path, title: str = '') -> Path:
    """Fig. 15 style: mean control commands (body frame) vs drag; forces in gf, moments in gf*cm as the paper."""
    plt = _pyplot()
    drag = np.array([r['applied'] for r in rows])
    cmd = np.array([r['commands'] for r in rows])
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.5))
    for j, name in enumerate(('Fx', 'Fy', 'Fz')):
        ax1.plot(drag / units.GF, cmd[:, j] / units.GF, 'o-', label=name)
    for j, name in enumerate(('Mx', 'My', 'Mz')):
        ax2.plot(drag / units.GF, cmd[:, 3 + j] / units.GF_CM, 's-', label=name)
    ax1.set_ylabel('mean force command (gf)')
    ax2.set_ylabel('mean moment command (gf cm)')
    for ax in (ax1, ax2):
        ax.set_xlabel('drag force (gf)')
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    return _save(plt, fig, title or 'Control commands vs drag force (cf. paper Fig. 15)', path)
