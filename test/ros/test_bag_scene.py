"""``msbs bag plot BAG --scene --at T``: the drawn geometry is the rig file's, the model is at the bag's pose of T."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from msbs_core.components.rotation import quat_to_matrix
from msbs_core.paths import repo_root
from msbs_core.sim.builders import rig_spec
from msbs_core.sim.run_config import load_run_config
from msbs_core.sim.scene import COIL_HEIGHT
from msbs_core.sim.scene_plot import draw_scene
from msbs_ros.bag.scene import scene_of, state_at
from msbs_testing.graph import read_bag

from msbs_ros import topics

SAMPLE = Path(repo_root() or '.') / 'bags' / 'sample_step'
Z = np.array([0.0, 0.0, 1.0])


def drawn(ax, gid: str) -> np.ndarray:
    """(N, 3) m: the finite points of the line drawn for shape ``gid``."""
    lines = [ln for ln in ax.get_lines() if ln.get_gid() == gid]
    assert len(lines) == 1, f'{gid}: {len(lines)} lines drawn'
    pts = np.stack(lines[0].get_data_3d(), axis=1) / 1e3
    return pts[np.isfinite(pts).all(axis=1)]


def assert_cylinder(pts, center, axis, radius, height, atol=1e-9):
    """Every drawn point on the cylinder of that centre, axis, radius and height (end circles and generators)."""
    d = pts - np.asarray(center)
    a = np.asarray(axis) / np.linalg.norm(axis)
    axial = d @ a
    radial = np.linalg.norm(d - np.outer(axial, a), axis=1)
    np.testing.assert_allclose(np.abs(axial), height / 2, atol=atol)
    np.testing.assert_allclose(radial, radius, atol=atol)


@pytest.fixture(scope='module')
def sample_bag():
    if not (SAMPLE / 'metadata.yaml').is_file():
        pytest.skip('bags/sample_step is not in this checkout')
    return read_bag(SAMPLE)


@pytest.mark.parametrize('at', [0.0, 0.5004, 1.0, 2.2, None])
def test_the_drawn_scene_is_the_rig_file_with_the_model_at_the_bag_pose(sample_bag, at):
    # the sample bag holds the true pose's display-rate sample (what --record records), the scene reads it
    recorded = sample_bag.get(topics.TRUE_POSE) or sample_bag[topics.sampled(topics.TRUE_POSE)]
    poses = [(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, m.pose) for _, m in recorded]
    t_ref, pose_ref = max((p for p in poses if at is None or p[0] <= at + 1e-9), key=lambda p: p[0])
    state = state_at(SAMPLE, at)
    assert state.pose_t == t_ref
    p, o = pose_ref.position, pose_ref.orientation
    np.testing.assert_array_equal(state.pose, [p.x, p.y, p.z, o.x, o.y, o.z, o.w])

    fig, rig_ax, close_ax = draw_scene(scene_of(state))
    rig = rig_spec(load_run_config())
    for c in rig.coils:
        assert_cylinder(drawn(rig_ax, c.name), c.center, c.axis, c.radius, COIL_HEIGHT)
    for m in rig.magnets:
        assert_cylinder(drawn(rig_ax, m.name), m.center, m.axis, m.outer_diameter / 2, m.thickness)
    rot = quat_to_matrix(state.pose[3:])
    body = load_run_config()['plant']['body']
    for ax in (rig_ax, close_ax):
        assert_cylinder(drawn(ax, 'model_body'), state.pose[:3], rot[:, 0], body['radius'], body['length'])
        for m in rig.model_magnets:
            assert_cylinder(drawn(ax, f'model_{m.name}'), state.pose[:3] + rot @ m.center, rot @ m.axis,
                            m.outer_diameter / 2, m.thickness)
    import matplotlib.pyplot as plt
    plt.close(fig)


@pytest.mark.slow
def test_msbs_bag_plot_scene_writes_the_png_and_refuses_bad_input(tmp_path, sample_bag):
    out = tmp_path / 'scene.png'
    run = subprocess.run([sys.executable, '-m', 'msbs_ros.cli', 'bag', 'plot', str(SAMPLE), '--scene', '--at', '1.0',
                          '-o', str(out)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    for bad in (['--at', 'soon'], ['--at', '-1'], ['-o', str(tmp_path / 'scene.txt')]):
        run = subprocess.run([sys.executable, '-m', 'msbs_ros.cli', 'bag', 'plot', str(SAMPLE), '--scene', *bad],
                             capture_output=True, text=True, timeout=120)
        assert run.returncode == 2, (bad, run.stderr)
        assert 'Traceback' not in run.stderr
    run = subprocess.run([sys.executable, '-m', 'msbs_ros.cli', 'bag', 'plot', str(tmp_path), '--scene'],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and 'Traceback' not in run.stderr, run.stderr
