"""Test publisher for the recorder tests: deterministic messages on a few topics, then a late topic.

Run as a subprocess: ``python talker.py --subs N --count C --rate HZ``. It waits until every publisher has N
matched subscriptions (the recorders), prints ``READY <wall time>``, publishes C messages per topic at HZ,
then creates ``/t/late`` (dynamic discovery), waits for ``--late-subs`` subscriptions, publishes ``--late-count``
messages, and prints one JSON line: ``{"sent": {topic: count}, "times": [wall time of each main-phase step]}``.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String

TOPICS = {'/t/pose': PoseStamped, '/t/joint': JointState, '/t/str': String}
LATE = '/t/late'
QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.VOLATILE)
#: the late topic is latched, so the recorded QoS differs per topic
LATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def make(topic: str, seq: int):
    """The message number ``seq`` of ``topic`` (the tests rebuild it to compare)."""
    if topic == '/t/pose':
        m = PoseStamped()
        m.header.stamp.sec, m.header.stamp.nanosec = seq // 1000, (seq % 1000) * 1_000_000
        m.header.frame_id = 'msbs_rig'
        m.pose.position.x, m.pose.position.y, m.pose.position.z = seq * 1e-3, -seq * 2e-3, 0.25
        m.pose.orientation.w = 1.0
        return m
    if topic == '/t/joint':
        m = JointState()
        m.header.stamp.sec = seq
        m.name = [f'coil{i}' for i in range(8)]
        m.effort = [seq + 0.5 * i for i in range(8)]
        return m
    return String(data=f'{topic} {seq}')


def wait_matched(node, pubs, n: int, timeout: float) -> None:
    end = time.monotonic() + timeout
    while any(p.get_subscription_count() < n for p in pubs):
        if time.monotonic() > end:
            counts = {p.topic_name: p.get_subscription_count() for p in pubs}
            print(f'talker: timeout waiting for {n} subscriptions: {counts}', file=sys.stderr, flush=True)
            sys.exit(1)
        rclpy.spin_once(node, timeout_sec=0.02)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument('--subs', type=int, default=1)
    ap.add_argument('--late-subs', type=int, default=None)
    ap.add_argument('--count', type=int, default=100)
    ap.add_argument('--late-count', type=int, default=20)
    ap.add_argument('--rate', type=float, default=200.0)
    ap.add_argument('--timeout', type=float, default=30.0)
    a = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node('bag_test_talker')
    pubs = {t: node.create_publisher(c, t, QOS) for t, c in TOPICS.items()}
    wait_matched(node, pubs.values(), a.subs, a.timeout)
    print(f'READY {time.time():.6f}', flush=True)
    times = []
    t0 = time.monotonic()
    for seq in range(a.count):
        while time.monotonic() < t0 + seq / a.rate:
            time.sleep(0.0002)
        for topic, pub in pubs.items():
            pub.publish(make(topic, seq))
        times.append(time.time())
    late = node.create_publisher(String, LATE, LATE_QOS)
    wait_matched(node, [late], a.subs if a.late_subs is None else a.late_subs, a.timeout)
    for seq in range(a.late_count):
        late.publish(make(LATE, seq))
        time.sleep(0.002)
    for pub in [*pubs.values(), late]:
        pub.wait_for_all_acked(rclpy.duration.Duration(seconds=2.0))
    sent = {**{t: a.count for t in TOPICS}, LATE: a.late_count}
    print(json.dumps({'sent': sent, 'times': times}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
