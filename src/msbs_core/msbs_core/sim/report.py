"""The result of an experiment run (written by the experiment driver, printed by ``msbs launch``).

File: numpy ``.npz`` with ``experiment`` (str), ``t`` (N,) s, ``pose`` (N, 6) true pose6 (m, rad), ``setpoint``
(N, 6), ``rmse`` (6,) m / rad, ``paper_rmse`` (6,) m / rad (nan where the paper gives none), and, for the drag
sweep, ``drag`` (M,) N, ``mean_commands`` (M, 6), ``wrench_estimate`` (M, 6).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from msbs_core import units
from msbs_core.rig.paper import STEP_RMSE

#: the paper's step RMSEs (Sec. 3.4, :data:`msbs_core.rig.paper.STEP_RMSE`) as a (6,) m / rad array
PAPER_RMSE_SI = np.array([STEP_RMSE[k] for k in units.POSE_NAMES])
DOF_LABELS = ('X [mm]', 'Y [mm]', 'Z [mm]', 'thX [deg]', 'thY [deg]', 'thZ [deg]')
_SCALE = np.array(units.POSE_DISPLAY_SCALE)
#: why a DOF's RMSE row has no figure, by experiment
NO_RMSE = {'step': "not enough data: the run ended before this DOF's step had settled",
           '': 'not enough data: no period recorded'}


def save_result(path: str | Path, **arrays: Any) -> None:
    path = Path(path)
    tmp = path.with_name(path.name + '.part.npz')
    np.savez(tmp, **arrays)
    tmp.replace(path)


def load_result(path: str | Path) -> dict[str, Any]:
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def format_result(result: dict[str, Any]) -> str:
    """The RMSE table beside the paper's (and, for the drag sweep, the mean commands per drag)."""
    exp = str(result.get('experiment', ''))
    rmse = np.asarray(result['rmse'], dtype=float) * _SCALE
    paper = np.asarray(result.get('paper_rmse', PAPER_RMSE_SI), dtype=float) * _SCALE
    lines = [f'RMSE of the {exp} experiment ({len(np.asarray(result.get("t", [])))} periods), true pose - setpoint',
             f'{"DOF":<10} {"this run":>12} {"paper":>10} {"ratio":>8}']
    for label, a, b in zip(DOF_LABELS, rmse, paper, strict=True):
        if not np.isfinite(a):  # said, not printed as nan: a short run has no window for this DOF
            lines.append(f'{label:<10} {"-":>12} {b:>10.4f} {"-":>8}   {NO_RMSE.get(exp, NO_RMSE[""])}')
            continue
        ratio = a / b if np.isfinite(b) and b != 0 else float('nan')
        lines.append(f'{label:<10} {a:>12.4f} {b:>10.4f} {ratio:>8.2f}')
    if 'diagnostics' in result:
        import json

        diag = json.loads(str(result['diagnostics']))
        wanted = ('real-time factor', 'deadline-met fraction', 'deadline misses', 'first deadline miss at t [s]',
                  'currents lateness p50 [ms]', 'currents lateness p99 [ms]', 'currents lateness max [ms]',
                  'control rate [Hz]', 'watchdog trips', 'periods skipped', 'first skipped period at t [s]')
        shown = [f'  {name.split(":")[0]}: {key} = {values[key]}' for name, values in sorted(diag.items())
                 for key in wanted if key in values]
        if shown:
            lines += ['', 'measured by the nodes (/diagnostics):', *shown]
    if 'drag' in result and 'wrench_estimate' in result:
        lines.append('')
        lines.append(f'{"drag [N]":>10} {"estimated Fx [N]":>17} {"mean commands (6-DOF wrench demand)":>40}')
        for d, est, cmd in zip(result['drag'], result['wrench_estimate'], result.get('mean_commands',
                                                                                      result['wrench_estimate']),
                               strict=False):
            lines.append(f'{d:>10.4f} {est[0]:>17.4f}   ' + ' '.join(f'{c:9.4f}' for c in np.ravel(cmd)))
    lost = str(result.get('lost', '')) or str(result.get('touchdown', ''))
    if lost:
        lines += ['', f'model lost: {lost}']
    return '\n'.join(lines)
