"""The printed result tables say why a DOF has no RMSE instead of printing nan (the launcher's table) or leaving
the row out (``msbs bag analyze``)."""
from __future__ import annotations

import numpy as np
from msbs_core.sim.report import DOF_LABELS, format_result
from msbs_ros.bag.analyze import format_table


def test_a_step_run_too_short_for_five_dofs_says_so_on_their_rows():
    rmse = np.array([1.2e-4, *[np.nan] * 5])
    text = format_result({'experiment': 'step', 't': np.arange(600) * 1e-3, 'rmse': rmse})
    rows = {line.split()[0] + ' ' + line.split()[1]: line for line in text.split('\n')[2:8]}
    assert 'nan' not in text
    assert '0.1200' in rows[DOF_LABELS[0]] and 'not enough data' not in rows[DOF_LABELS[0]]
    for label in DOF_LABELS[1:]:
        assert "not enough data: the run ended before this DOF's step had settled" in rows[label], text


def test_bag_analyze_names_every_dof_and_why_one_has_no_figure():
    text = format_table({'x': 1e-4, 'y': 2e-4, 'roll': float('nan')})
    lines = text.split('\n')[2:]
    assert [line.split()[0] for line in lines] == ['x', 'y', 'z', 'roll', 'pitch', 'yaw']
    assert lines[0].endswith('0.1000 mm') and lines[1].endswith('0.2000 mm')
    assert all('not enough data' in line for line in lines[2:]), text
