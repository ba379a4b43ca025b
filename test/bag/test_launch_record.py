"""``msbs launch --record`` of a step run: the bag fills every panel of the shipped Foxglove layout (each topic the
layout reads has messages), holds no 1 kHz chain topic (recording costs the chain nothing per period), holds the
true pose of every period (the pose batch) equal to the run's own result, bit for bit, and decodes message for
message with rosbags' AnyReader and with ``mcap`` + ``mcap_ros2``."""
from __future__ import annotations

import json

import numpy as np
import pytest
from msbs_core.paths import config_dir
from msbs_core.sim.report import load_result
from msbs_testing.graph import Launch

from msbs_ros import topics

pytestmark = [pytest.mark.timeout(400), pytest.mark.graph]


def layout_topics() -> set[str]:
    """Every topic the shipped layout reads: the plots' message paths and the 3D panel's topics."""
    cfg = json.loads((config_dir() / 'foxglove' / 'msbs.json').read_text())['configById']
    names = set()
    for key, panel in cfg.items():
        if key.startswith('Plot!'):
            for path in panel['paths']:
                names.add(next(t for t in sorted(topics.TOPIC_BY_NAME, key=len, reverse=True)
                               if path['value'].startswith(t + '.')))
        if key.startswith('3D!'):
            names.update(panel['topics'])
    return names


@pytest.fixture(scope='module')
def step_run(tmp_path_factory):
    from msbs_testing.domains import DomainLease

    tmp = tmp_path_factory.mktemp('launch_record')
    lease = DomainLease(1)
    try:
        with Launch('--mode', 'lockstep', '--experiment', 'step', '--duration', '4', '--seed', '5', '--record',
                    str(tmp / 'bag'), '--result', str(tmp / 'run.npz'), domain_id=lease.id, cwd=tmp) as launch:
            code, out = launch.wait(300)
    finally:
        lease.release()
    assert code == 0, out[-3000:]
    return tmp / 'bag', load_result(tmp / 'run.npz')


def test_the_bag_fills_every_panel_of_the_shipped_layout(step_run):
    from msbs_ros.bag.info import read_bag_info

    bag, _ = step_run
    counts = {t.name: t.count for t in read_bag_info(bag).topics}
    wanted = layout_topics()
    assert topics.SCENE in wanted and topics.sampled(topics.MEASURED_POSE) in wanted
    empty = sorted(t for t in wanted if not counts.get(t))
    assert not empty, f'layout topics without messages: {empty}; recorded {counts}'
    chain = {topics.TRUE_POSE, topics.MEASURED_POSE, topics.CURRENT_COMMAND, topics.COIL_CURRENTS,
             topics.WRENCH_ESTIMATE}
    assert not chain & set(counts), f'1 kHz chain topics recorded: {sorted(chain & set(counts))}'


def test_the_pose_batch_holds_every_period_of_the_result_bit_for_bit(step_run):
    from msbs_ros.bag.analyze import bag_trajectory

    bag, result = step_run
    traj = bag_trajectory(bag)
    k_bag, k_run = np.rint(traj.t * 1e3).astype(int), np.rint(result['t'] * 1e3).astype(int)
    assert np.array_equal(k_bag[:len(k_run)], k_run), 'the bag lacks periods of the run'
    assert np.array_equal(traj.pose[:len(k_run)], result['pose'])  # the same quaternions, the same conversion


def test_independent_readers_decode_every_message(step_run):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from msbs_ros.bag.info import read_bag_info
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    bag, _ = step_run
    expected = {t.name: t.count for t in read_bag_info(bag).topics}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        seen: dict[str, int] = {}
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            seen[conn.topic] = seen.get(conn.topic, 0) + 1
    assert seen == {k: v for k, v in expected.items() if v}
    decoded: dict[str, int] = {}
    for path in sorted(bag.glob('*.mcap')):
        with path.open('rb') as f:
            for _schema, channel, _message, _msg in make_reader(f, decoder_factories=[DecoderFactory()]) \
                    .iter_decoded_messages():
                decoded[channel.topic] = decoded.get(channel.topic, 0) + 1
    assert decoded == seen


def test_the_bag_has_frames_that_follow_the_model(step_run):
    """/tf (msbs_ros.frames): one TFMessage per sampled pose, msbs_rig -> msbs_model from the true pose and
    msbs_rig -> msbs_model_measured from the measured one, stamped and placed as that pose."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from msbs_ros import frames

    bag, _ = step_run
    poses: dict[str, list] = {name: [] for name in frames.SOURCES}
    tfs: dict[str, list] = {topics.BODY_FRAME: [], frames.MEASURED_FRAME: []}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, t, raw in reader.messages():
            if conn.topic in poses:
                msg = reader.deserialize(raw, conn.msgtype)
                pose = msg.pose.pose if conn.topic.startswith(topics.MEASURED_POSE) else msg.pose
                poses[conn.topic].append((t, msg.header.stamp.sec, msg.header.stamp.nanosec, pose.position.x,
                                          pose.position.z, pose.orientation.w))
            elif conn.topic == frames.TF:
                assert conn.msgtype == frames.TF_TYPE
                (tr,) = reader.deserialize(raw, conn.msgtype).transforms
                assert tr.header.frame_id == topics.RIG_FRAME
                tfs[tr.child_frame_id].append((t, tr.header.stamp.sec, tr.header.stamp.nanosec,
                                               tr.transform.translation.x, tr.transform.translation.z,
                                               tr.transform.rotation.w))
    for name, (_, child) in frames.SOURCES.items():
        assert len(poses[name]) > 10 and tfs[child] == poses[name], (name, len(tfs[child]), len(poses[name]))
