"""msbs_ros.frames: the TFMessage derived from a sampled pose carries that pose, parent msbs_rig, child the
source's frame, stamped as the pose; a namespaced source feeds its namespace's /tf."""
from __future__ import annotations

from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from rclpy.serialization import serialize_message

from msbs_ros import frames, topics


def _fill(msg, pose) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345
    msg.header.frame_id = topics.RIG_FRAME
    pose.position.x, pose.position.y, pose.position.z = 0.001, -0.002, -0.04
    pose.orientation.x, pose.orientation.w = 0.6, 0.8


def test_each_pose_source_gives_one_transform_of_that_pose():
    true, measured = PoseStamped(), PoseWithCovarianceStamped()
    _fill(true, true.pose)
    _fill(measured, measured.pose.pose)
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    for source, msg, child in ((topics.sampled(topics.TRUE_POSE), true, topics.BODY_FRAME),
                               (topics.sampled(topics.MEASURED_POSE), measured, frames.MEASURED_FRAME)):
        (tr,) = store.deserialize_cdr(frames.tf_from_pose(source, serialize_message(msg)), frames.TF_TYPE).transforms
        assert (tr.header.frame_id, tr.child_frame_id) == (topics.RIG_FRAME, child)
        assert (tr.header.stamp.sec, tr.header.stamp.nanosec) == (12, 345)
        t, q = tr.transform.translation, tr.transform.rotation
        assert (t.x, t.y, t.z, q.x, q.y, q.z, q.w) == (0.001, -0.002, -0.04, 0.6, 0.0, 0.0, 0.8)


def test_frame_sources_and_their_tf_topics():
    assert frames.tf_topic(topics.sampled(topics.TRUE_POSE)) == '/tf'
    assert frames.tf_topic('/rig2' + topics.sampled(topics.MEASURED_POSE)) == '/rig2/tf'
    assert frames.tf_topic(topics.TRUE_POSE) is None  # the 1 kHz stream feeds no frames: only its samples
    text, type_hash = frames.definition()
    assert 'geometry_msgs/TransformStamped[] transforms' in text and type_hash.startswith('RIHS01_')
