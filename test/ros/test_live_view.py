"""The Foxglove live view: a WebSocket client reads the advertised channels, subscribes, and decodes poses equal
to the plant's; a non-loopback bind address is refused unless --foxglove-host is given."""
from __future__ import annotations

import socket
import subprocess
import sys

import numpy as np
import pytest
from msbs_core.components.rotation import rpy_from_quat
from msbs_core.sim.report import load_result
from msbs_testing.foxglove_client import collect
from msbs_testing.graph import Launch, ros_env

from msbs_ros import frames, topics

pytestmark = pytest.mark.timeout(240)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


POSE = topics.sampled(topics.TRUE_POSE)


def test_live_view_streams_the_plants_poses(tmp_path, domain_id):
    from rosbags.typesys import Stores, get_typestore

    port = free_port()
    result_file = tmp_path / 'step.npz'
    with Launch('--mode', 'lockstep', '--experiment', 'step', '--duration', '3', '--rtf', '0.5', '--foxglove',
                str(port), '--result', str(result_file), domain_id=domain_id) as launch:
        # every channel the test reads is waited for (the setpoints come once, when the live view's reader matched
        # the driver's transient-local writer; a payload sent before this client subscribed is not waited for past
        # the run's end, which closes the connection)
        channels, got = collect(f'ws://127.0.0.1:{port}', {POSE: 10, topics.SCENE: 1, frames.TF: 10,
                                                          topics.SETPOINT: 1, topics.DIAGNOSTICS: 1,
                                                          topics.sampled(topics.COIL_CURRENTS): 1}, 120)
        code, out = launch.wait(200)
    assert code == 0, out[-3000:]
    # the per-period streams under their samples' names (as a --record bag holds them and the layout reads them)
    for topic in (POSE, topics.SETPOINT, topics.sampled(topics.COIL_CURRENTS), topics.SCENE, topics.DIAGNOSTICS):
        assert topic in channels, f'{topic} not advertised: {sorted(channels)}'
        ch = channels[topic]
        assert (ch['encoding'], ch['schemaEncoding'], ch['schemaName']) == \
            ('cdr', 'ros2msg', topics.TOPIC_BY_NAME[topic].type)
    assert not {topics.TRUE_POSE, topics.COIL_CURRENTS} & set(channels)
    assert (channels[frames.TF]['schemaName'], channels[frames.TF]['encoding']) == (frames.TF_TYPE, 'cdr')
    assert len(got[POSE]) >= 10 and got[topics.SCENE], {t: len(v) for t, v in got.items()}
    store = get_typestore(Stores.ROS2_JAZZY)
    r = load_result(result_file)
    dt = r['t'][1] - r['t'][0]
    compared = 0
    for payload in got[POSE]:
        msg = store.deserialize_cdr(payload, 'geometry_msgs/msg/PoseStamped')
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        k = int(np.argmin(np.abs(r['t'] - t)))
        if abs(r['t'][k] - t) > dt / 2:
            continue  # after the driver's last period
        p, o = msg.pose.position, msg.pose.orientation
        np.testing.assert_array_equal([p.x, p.y, p.z], r['pose'][k, :3])
        np.testing.assert_allclose(rpy_from_quat(np.array([o.x, o.y, o.z, o.w])), r['pose'][k, 3:], atol=1e-12)
        compared += 1
    assert compared >= 5
    # the frames: msbs_rig -> msbs_model as the sampled poses place the model, and the measured one
    children = set()
    for payload in got[frames.TF]:
        (tr,) = store.deserialize_cdr(payload, frames.TF_TYPE).transforms
        assert tr.header.frame_id == topics.RIG_FRAME
        children.add(tr.child_frame_id)
    assert children == {topics.BODY_FRAME, frames.MEASURED_FRAME}, {t: len(v) for t, v in got.items()}
    markers = store.deserialize_cdr(got[topics.SCENE][-1], 'visualization_msgs/msg/MarkerArray').markers
    assert {m.ns for m in markers} >= {'coils', 'model', 'magnets', 'section'}


def test_a_remote_bind_address_is_refused_unless_asked_for(domain_id):
    for args, code, said in ((['--foxglove-host', '10.1.2.3x'], 2, 'not an IP address'),):
        run = subprocess.run([sys.executable, '-m', 'msbs_ros.cli', 'launch', '--domain-id', str(domain_id), *args],
                             env=ros_env(domain_id), capture_output=True, text=True, timeout=120)
        assert run.returncode == code and said in run.stderr and 'Traceback' not in run.stderr, run.stderr
    # the node itself refuses a remote host unless allow_remote (what --foxglove-host sets)
    run = subprocess.run([sys.executable, '-m', 'msbs_ros.cli', 'run', 'live_view', '--ros-args', '-p',
                          'host:=0.0.0.0', '-p', 'port:=0'], env=ros_env(domain_id), capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 2 and 'not a loopback address' in run.stderr + run.stdout, run
