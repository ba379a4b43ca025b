"""The scene builder: every shape where the rig file and the pose put it (SI, rig frame)."""
from __future__ import annotations

import numpy as np
import pytest
from msbs_core.components.rotation import quat_from_rpy, quat_to_matrix
from msbs_core.sim.builders import rig_spec
from msbs_core.sim.run_config import load_run_config
from msbs_core.sim.scene import COIL_HEIGHT, current_color, quat_z_to, scene_builder

Z = np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope='module')
def cfg():
    return load_run_config()


def by_name(shapes):
    return {s.name: s for s in shapes}


@pytest.mark.parametrize('axis', [(0, 0, 1), (0, 0, -1), (1, 0, 0), (0.3, -0.4, 0.5), (0, 1e-9, -1)])
def test_quat_z_to_turns_z_onto_the_axis(axis):
    a = np.array(axis, dtype=float) / np.linalg.norm(axis)
    q = quat_z_to(np.array(axis, dtype=float))
    assert abs(np.linalg.norm(q) - 1) < 1e-12
    np.testing.assert_allclose(quat_to_matrix(q) @ Z, a, atol=1e-12)


def test_coils_and_magnets_equal_the_rig_file(cfg):
    rig = rig_spec(cfg)
    shapes = by_name(scene_builder(cfg).frame((0, 0, -0.04, 0, 0, 0, 1), currents=[1.0] * 8))
    assert len(rig.coils) == 8
    for c in rig.coils:
        s = shapes[c.name]
        assert s.kind == 'cylinder'
        np.testing.assert_array_equal(s.position, c.center)
        np.testing.assert_allclose(quat_to_matrix(s.orientation) @ Z, c.axis, atol=1e-12)
        np.testing.assert_allclose(s.size, [2 * c.radius, 2 * c.radius, COIL_HEIGHT])
        assert '+1.00 A' in shapes[f'{c.name}_label'].text
    for m in rig.magnets:
        s = shapes[m.name]
        np.testing.assert_array_equal(s.position, m.center)
        np.testing.assert_allclose(quat_to_matrix(s.orientation) @ Z, m.axis, atol=1e-12)
        np.testing.assert_allclose(s.size, [m.outer_diameter, m.outer_diameter, m.thickness])
    half = rig.test_section
    np.testing.assert_allclose(shapes['test_section'].size,
                               [2 * half['half_length_x'], 2 * half['half_width_y'], 2 * half['half_height_z']])


def test_model_and_ghost_follow_their_poses(cfg):
    rig = rig_spec(cfg)
    body = cfg['plant']['body']
    true_p, true_q = np.array([0.01, -0.02, -0.035]), quat_from_rpy(0.1, -0.2, 0.3)
    meas_p, meas_q = np.array([0.0, 0.0, -0.04]), quat_from_rpy(0.0, 0.05, 0.0)
    shapes = by_name(scene_builder(cfg).frame((*true_p, *true_q), (*meas_p, *meas_q)))
    for prefix, p, q in (('model_', true_p, true_q), ('ghost_', meas_p, meas_q)):
        rot = quat_to_matrix(q)
        b = shapes[f'{prefix}body']
        np.testing.assert_allclose(b.position, p)
        np.testing.assert_allclose(quat_to_matrix(b.orientation) @ Z, rot[:, 0], atol=1e-12)  # along body x
        np.testing.assert_allclose(b.size, [2 * body['radius'], 2 * body['radius'], body['length']])
        for m in rig.model_magnets:
            s = shapes[f'{prefix}{m.name}']
            np.testing.assert_allclose(s.position, p + rot @ m.center, atol=1e-15)
            np.testing.assert_allclose(quat_to_matrix(s.orientation) @ Z, rot @ m.axis, atol=1e-12)
    assert shapes['ghost_body'].color[3] < shapes['model_body'].color[3]


def test_coil_colour_follows_the_current_sign_and_magnitude():
    assert current_color(0.0, 20.0)[:3] == (1.0, 1.0, 1.0)
    r, g, b, _ = current_color(10.0, 20.0)
    assert r == 1.0 and g == b == 0.5
    r, g, b, _ = current_color(-40.0, 20.0)
    assert (r, g, b) == (0.0, 0.0, 1.0)


def test_touchdowns_are_marked_where_they_happened(cfg):
    shapes = by_name(scene_builder(cfg).frame((0, 0, -0.04, 0, 0, 0, 1),
                                              touchdowns=[((0.0, 0.0, -0.16), 'floor', 1.25)]))
    np.testing.assert_array_equal(shapes['touchdown0'].position, [0.0, 0.0, -0.16])
    assert 'floor' in shapes['touchdown0_label'].text and '1.250 s' in shapes['touchdown0_label'].text
