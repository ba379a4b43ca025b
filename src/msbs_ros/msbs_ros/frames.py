"""Frames: ``/tf`` (``tf2_msgs/msg/TFMessage``) derived from the model's poses, for bags and the live view.

``msbs_rig -> msbs_model`` from the true pose and ``msbs_rig -> msbs_model_measured`` from the measured pose, one
transform per message of their display-rate samples (``topics.sampled``), stamped as the pose.  The ROS wheels of
this project have no ``tf2_msgs`` (``../shared/ENVIRONMENT.md``): no node can create a /tf publisher, so the live
graph carries no /tf.  The recorder writes a TFMessage beside every sampled pose it records and the live view sends
the same on its Foxglove server, both serialised with rosbags' Jazzy type store (the CDR rosbag2 and RViz read), so
RViz (from a bag) and Foxglove (bag or live) follow the model with the fixed frame ``msbs_rig``.  A namespaced
graph's frames go on its own ``<namespace>/tf``.
"""
from __future__ import annotations

from functools import cache

from msbs_ros import topics

TF = '/tf'
TF_TYPE = 'tf2_msgs/msg/TFMessage'
MEASURED_FRAME = 'msbs_model_measured'  #: the model where the laser sensor sees it
#: root-namespace name of a frame source (a sampled pose stream) -> (its message type, the child frame)
SOURCES = {topics.sampled(topics.TRUE_POSE): ('geometry_msgs/msg/PoseStamped', topics.BODY_FRAME),
           topics.sampled(topics.MEASURED_POSE): ('geometry_msgs/msg/PoseWithCovarianceStamped', MEASURED_FRAME)}


@cache
def _store():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def tf_topic(source: str) -> str | None:
    """The /tf topic that a pose topic ``source`` (possibly namespaced) feeds, or None if it feeds none."""
    for name in SOURCES:
        if source.endswith(name):
            return source[:-len(name)] + TF
    return None


def definition() -> tuple[str, str]:
    """(ros2msg definition text, RIHS01 type hash) of TFMessage, for a bag's channel or a live view's schema."""
    store = _store()
    return store.generate_msgdef(TF_TYPE, ros_version=2)[0], store.hash_rihs01(TF_TYPE)


def tf_from_pose(source: str, data: bytes | memoryview) -> bytes:
    """The CDR of a TFMessage with one transform, parent the pose's frame (``msbs_rig`` if empty) and child the
    source's frame (:data:`SOURCES`), from the CDR ``data`` of one message of pose topic ``source``."""
    store = _store()
    name = next(n for n in SOURCES if source.endswith(n))
    msgtype, child = SOURCES[name]
    msg = store.deserialize_cdr(bytes(data), msgtype)
    pose = msg.pose.pose if msgtype.endswith('WithCovarianceStamped') else msg.pose
    t = store.types
    header = t['std_msgs/msg/Header'](stamp=msg.header.stamp, frame_id=msg.header.frame_id or topics.RIG_FRAME)
    p = pose.position
    transform = t['geometry_msgs/msg/Transform'](translation=t['geometry_msgs/msg/Vector3'](x=p.x, y=p.y, z=p.z),
                                                  rotation=pose.orientation)
    stamped = t['geometry_msgs/msg/TransformStamped'](header=header, child_frame_id=child, transform=transform)
    return bytes(store.serialize_cdr(t[TF_TYPE](transforms=[stamped]), TF_TYPE))
