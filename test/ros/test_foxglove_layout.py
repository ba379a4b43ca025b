"""The shipped Foxglove layout (config/foxglove/msbs.json): every panel placed, every plotted path a field of the
topic's type in the interface table, the 3D panel on the scene in the rig frame."""
from __future__ import annotations

import importlib
import json
import re

import pytest
from msbs_core.paths import config_dir

from msbs_ros import topics

LAYOUT = config_dir() / 'foxglove' / 'msbs.json'


def leaves(node):
    if isinstance(node, str):
        return [node]
    return leaves(node['first']) + leaves(node['second'])


def message_of(topic: str):
    pkg, _, name = topics.TOPIC_BY_NAME[topic].type.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)()


def resolve(path: str) -> None:
    """AssertionError unless ``/topic.field.field[i]`` names a field of the topic's message type."""
    topic = next((t for t in sorted(topics.TOPIC_BY_NAME, key=len, reverse=True) if path.startswith(t + '.')), None)
    assert topic is not None, f'{path}: no topic of the interface table'
    value = message_of(topic)
    for part in path[len(topic) + 1:].split('.'):
        m = re.fullmatch(r'(\w+)(\[\d+\])?', part)
        assert m, f'{path}: {part!r}'
        assert hasattr(value, m.group(1)), f'{path}: {type(value).__name__} has no field {m.group(1)}'
        value = getattr(value, m.group(1))
        if m.group(2):
            assert hasattr(value, '__len__'), f'{path}: {m.group(1)} is not an array'
            value = 0.0


@pytest.fixture(scope='module')
def layout():
    return json.loads(LAYOUT.read_text())


def test_every_panel_is_placed_once(layout):
    placed = leaves(layout['layout'])
    assert sorted(placed) == sorted(layout['configById'])


def test_plots_name_fields_of_the_interface_table(layout):
    plots = {k: v for k, v in layout['configById'].items() if k.startswith('Plot!')}
    paths = [p['value'] for cfg in plots.values() for p in cfg['paths']]
    assert len(plots) == 8 and len(paths) >= 8 * 3
    for path in paths:
        resolve(path)
    for dof in ('x', 'y', 'z'):
        # the streams' display-rate samples (what the live view serves and a --record bag holds), not the 1 kHz
        # chain topics
        assert f'{topics.sampled(topics.TRUE_POSE)}.pose.position.{dof}' in paths
        assert f'{topics.sampled(topics.MEASURED_POSE)}.pose.pose.position.{dof}' in paths
        assert f'{topics.SETPOINT}.pose.position.{dof}' in paths
    assert all(f'{topics.sampled(topics.COIL_CURRENTS)}.effort[{i}]' in paths for i in range(8))
    assert any(p.startswith(topics.sampled(topics.WRENCH_ESTIMATE)) for p in paths)
    # plotted on the log (receive) time, the playhead's in both modes: a realtime bag's log times are the wall
    # clock while its header stamps start at 0
    assert {p['timestampMethod'] for cfg in plots.values() for p in cfg['paths']} == {'receiveTime'}


def test_the_3d_panel_shows_the_scene_and_diagnostics_are_summarised(layout):
    cfg = layout['configById']
    three_d = next(v for k, v in cfg.items() if k.startswith('3D!'))
    assert three_d['followTf'] == topics.RIG_FRAME and three_d['topics'][topics.SCENE]['visible']
    assert next(v for k, v in cfg.items() if k.startswith('DiagnosticSummary!'))['topicToRender'] == topics.DIAGNOSTICS


def test_the_generated_layout_of_the_paper_rig_is_the_shipped_one(tmp_path):
    import subprocess
    import sys

    from msbs_ros.layout import build_layout

    assert build_layout([f'coil{i}' for i in range(8)]) == json.loads(LAYOUT.read_text())
    out = tmp_path / 'layout.json'
    run = subprocess.run([sys.executable, '-m', 'msbs_ros.cli', 'layout', '-o', str(out)], capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0 and 'for 8 coils' in run.stdout, run
    assert json.loads(out.read_text()) == json.loads(LAYOUT.read_text())


def test_a_layout_for_a_12_coil_rig_in_a_namespace(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    from msbs_core.rig import load_rig

    rig = Path(__file__).resolve().parents[1] / 'design' / 'rig12.yaml'
    out = tmp_path / 'layout.json'
    run = subprocess.run([sys.executable, '-m', 'msbs_ros.cli', 'layout', '--rig', str(rig), '--namespace', 'rig2',
                          '-o', str(out)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0 and 'for 12 coils' in run.stdout, run
    generated = json.loads(out.read_text())
    currents = generated['configById']['Plot!currents']['paths']
    assert [p['label'] for p in currents] == list(load_rig(rig).coil_names)
    assert [p['value'] for p in currents] == [f'/rig2{topics.sampled(topics.COIL_CURRENTS)}.effort[{i}]'
                                              for i in range(12)]
    plots = [p['value'] for k, v in generated['configById'].items() if k.startswith('Plot!') for p in v['paths']]
    assert all(p.startswith('/rig2/msbs/') for p in plots)
    for path in plots:
        resolve(path[len('/rig2'):])  # the same fields as the root graph's
    three_d = generated['configById']['3D!scene']
    assert list(three_d['topics']) == [f'/rig2{topics.SCENE}']
    assert generated['configById']['DiagnosticSummary!diag']['topicToRender'] == topics.DIAGNOSTICS  # global
    bad = subprocess.run([sys.executable, '-m', 'msbs_ros.cli', 'layout', '--namespace', 'no spaces', '-o',
                          str(tmp_path / 'x.json')], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and bad.stdout.count('\n') == 1 and 'namespace' in bad.stdout, bad
    assert not (tmp_path / 'x.json').exists()
