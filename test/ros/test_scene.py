"""The scene node on a launched graph: the rig's geometry on the wire equals the rig file, and the model's marker
is at the plant's pose of the marker's stamp."""
from __future__ import annotations

import numpy as np
import pytest
from msbs_core.components.rotation import quat_from_rpy, quat_to_matrix
from msbs_core.sim.builders import rig_spec
from msbs_core.sim.report import load_result
from msbs_core.sim.run_config import load_run_config
from msbs_testing.graph import Launch, Probe

from msbs_ros import qos, topics

pytestmark = pytest.mark.timeout(240)
Z = np.array([0.0, 0.0, 1.0])


def _pos(m):
    return np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z])


def _axis(m):
    o = m.pose.orientation
    return quat_to_matrix(np.array([o.x, o.y, o.z, o.w])) @ Z


def test_scene_geometry_equals_the_rig_file_and_the_model_follows_the_plant(tmp_path, domain_id):
    from visualization_msgs.msg import MarkerArray

    probe = Probe(domain_id, [(MarkerArray, topics.SCENE, qos.SCENE)])
    result_file = tmp_path / 'step.npz'
    try:
        with Launch('--mode', 'lockstep', '--experiment', 'step', '--duration', '2', '--result', str(result_file),
                    domain_id=domain_id) as launch:
            code, out = launch.wait(200)
        assert code == 0, out[-3000:]
        frames = [m for _, m in probe.received[topics.SCENE]]
    finally:
        probe.close()
    assert len(frames) >= 2, 'no scene published during the run'
    r = load_result(result_file)
    cfg = load_run_config()
    rig = rig_spec(cfg)
    dt = 1.0 / cfg['control']['rate']
    stamps = set()
    ghosts = 0
    for frame in frames:
        markers = {(m.ns, m.id): m for m in frame.markers}
        named = {}
        for m in frame.markers:
            assert m.header.frame_id == topics.RIG_FRAME
            named.setdefault(m.ns, []).append(m)
        coils = named['coils']
        assert len(coils) == len(rig.coils) == 8
        for m, c in zip(coils, rig.coils, strict=True):
            np.testing.assert_array_equal(_pos(m), c.center)
            np.testing.assert_allclose(_axis(m), c.axis, atol=1e-12)
            assert m.scale.x == m.scale.y == pytest.approx(2 * c.radius)
        for m, pm in zip(named['magnets'], rig.magnets, strict=True):
            np.testing.assert_array_equal(_pos(m), pm.center)
            np.testing.assert_allclose(_axis(m), pm.axis, atol=1e-12)
        # the model: body first, then its magnets; at the plant's pose of the frame's stamp
        stamp = frame.markers[0].header.stamp
        t = stamp.sec + stamp.nanosec * 1e-9
        if t > r['t'][-1] + dt / 2:
            continue  # the plant ran on a few periods after the driver's last one
        stamps.add(round(t / dt))
        k = int(np.argmin(np.abs(r['t'] - t)))
        assert abs(r['t'][k] - t) < dt / 2, f'scene stamp {t} not a period of the run'
        pose = r['pose'][k]
        rot = quat_to_matrix(quat_from_rpy(*pose[3:]))
        body, *magnets = named['model']
        np.testing.assert_allclose(_pos(body), pose[:3], atol=1e-12)
        np.testing.assert_allclose(_axis(body), rot[:, 0], atol=1e-9)
        for m, mm in zip(magnets, rig.model_magnets, strict=True):
            np.testing.assert_allclose(_pos(m), pose[:3] + rot @ mm.center, atol=1e-9)
        if 'ghost' in named:  # once the first measurement is in
            assert len(named['ghost']) == 1 + len(rig.model_magnets)
            ghosts += 1
        assert len(markers) == len(frame.markers)  # ids unique within a frame
    assert len(stamps) >= 2, 'the model never moved in the scene'
    assert ghosts, 'the measured pose never appeared'
