"""PNG figures of ``msbs design``: the authority map, power vs drag, supply power over the step experiment, and a
sweep's metrics against each varied key (matplotlib, Agg backend)."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from msbs_core.control.allocation import WRENCH_NAMES

_POSE_UNITS = {'x': (1e3, 'mm'), 'y': (1e3, 'mm'), 'z': (1e3, 'mm'), 'roll': (57.29577951308232, 'deg'),
               'pitch': (57.29577951308232, 'deg'), 'yaw': (57.29577951308232, 'deg')}


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def report_figures(report: dict, folder: Path) -> list[Path]:
    """authority_map.png, holding_power.png, step_supply_power.png (those the report has data for)."""
    plt = _pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    amap = report.get('authority_map')
    if amap:
        fig, axes = plt.subplots(2, 3, figsize=(12, 7), sharey=False)
        for q, (pose, ax) in enumerate(zip(amap['pose'], axes.ravel(), strict=True)):
            s, unit = _POSE_UNITS[pose]
            x = np.array(amap['offsets'][q]) * s
            v = np.array(amap['values'][pose])
            for j, w in enumerate(WRENCH_NAMES[:3]):
                ax.plot(x, v[:, j], 'o-', label=f'{w} (N)')
            ax2 = ax.twinx()
            for j, w in enumerate(WRENCH_NAMES[3:], start=3):
                ax2.plot(x, v[:, j] * 1e3, 's--', label=f'{w} (mN m)')
            ax.set_xlabel(f'{pose} offset ({unit})')
            ax.set_ylabel('force authority (N)')
            ax2.set_ylabel('moment authority (mN m)')
            if q == 0:
                ax.legend(loc='lower left', fontsize=7)
                ax2.legend(loc='lower right', fontsize=7)
        fig.suptitle('Authority over the operating range (largest pure force / moment within the current limit)')
        fig.tight_layout()
        out.append(_save(plt, fig, folder / 'authority_map.png'))
    sweep = report.get('drag_sweep')
    if sweep and 'total_power_W' in sweep:
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(sweep['drag_N'], sweep['total_power_W'], 'b-')
        ax.set_xlabel('steady drag along +x (N)')
        ax.set_ylabel('I^2 R of all coils (W)', color='b')
        ax2 = ax.twinx()
        ax2.plot(sweep['drag_N'], sweep['max_current_A'], 'r--')
        ax2.set_ylabel('largest coil current (A)', color='r')
        ax.set_title('Holding power vs drag (to the x capacity)')
        fig.tight_layout()
        out.append(_save(plt, fig, folder / 'holding_power.png'))
    step = report.get('dynamic', {}).get('step', {})
    if 'supply_power_W' in step and '_step_t' in report:
        fig, ax = plt.subplots(figsize=(8, 4))
        ax.plot(report['_step_t'], np.asarray(step['supply_power_W']) * 1e-3, 'k-', lw=0.7)
        ax.set_xlabel('t (s)')
        ax.set_ylabel('supply power (kW)')
        ax.set_title(f'Supply power over the step experiment (peak {step["peak_supply_power_W"] / 1e3:.2f} kW, '
                     f'mean {step["mean_supply_power_W"]:.1f} W)')
        fig.tight_layout()
        out.append(_save(plt, fig, folder / 'step_supply_power.png'))
    return out


def _save(plt, fig, path: Path) -> Path:
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _slug(text: str) -> str:
    return re.sub(r'[^A-Za-z0-9_.-]+', '_', text).strip('_')[:80]


def sweep_figures(header: list[str], body: list[list], varied: list[str], metrics: list[str],
                  folder: Path) -> list[Path]:
    """One PNG per metric name and varied key: each column of the metric against the key (failed rows left out)."""
    plt = _pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    ok = [r for r in body if r[-2] == 'ok']
    out = []
    for key in varied:
        kx = header.index(key)
        for m in metrics:
            cols = [c for c in header if c == m or c.startswith(m + '.') or c.startswith(m + '[')]
            if not cols or not ok:
                continue
            fig, ax = plt.subplots(figsize=(6, 4))
            x = np.array([r[kx] for r in ok], float)
            order = np.argsort(x, kind='stable')
            for c in cols[:12]:
                y = np.array([np.nan if r[header.index(c)] is None else r[header.index(c)] for r in ok], float)
                ax.plot(x[order], y[order], 'o-', label=c)
            ax.set_xlabel(key)
            ax.set_ylabel(m)
            ax.legend(fontsize=7)
            ax.set_title(f'{m} vs {key}')
            fig.tight_layout()
            out.append(_save(plt, fig, folder / f'{_slug(m)}_vs_{_slug(key)}.png'))
    return out
