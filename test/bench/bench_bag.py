"""Benchmark of the bag tools (prints figures; not a test).

1. Recorder throughput, both storages: ``msbs bag record`` in a subprocess, the test talker publishing 3 topics
   as fast as it can (``--rate``), reported as messages recorded per second of recording and drops.
2. BagWriter alone (no ROS), both storages: messages per second.
3. ``msbs bag info`` on a small bag and a 100x larger one: in-process time (median of 5) and CLI wall time.

Run: ``.venv/bin/python test/bench/bench_bag.py [--count N] [--rate HZ]`` (ROS_DOMAIN_ID 50-51 used).
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
TALKER = HERE.parent / 'bag' / 'talker.py'


def env(domain: int) -> dict[str, str]:
    e = dict(os.environ)
    e.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return e


def recorder_throughput(tmp: Path, storage: str, domain: int, count: int, rate: float) -> None:
    from rosbags.highlevel import AnyReader

    bag = tmp / f'rec_{storage}'
    rec = subprocess.Popen([sys.executable, '-m', 'msbs_ros.cli', 'bag', 'record', '-s', storage, '-e', '^/t/',
                            '-o', str(bag)], env=env(domain), stderr=subprocess.PIPE, text=True)
    try:
        talk = subprocess.run([sys.executable, str(TALKER), '--count', str(count), '--rate', str(rate),
                               '--late-count', '0'], env=env(domain), capture_output=True, text=True, timeout=300,
                              check=True)
        sent = json.loads(talk.stdout.strip().splitlines()[-1])
        times = sent['times']
        time.sleep(0.5)
    finally:
        rec.send_signal(signal.SIGINT)
        rec.communicate(timeout=30)
    with AnyReader([bag]) as reader:
        stamps = [ts for _, ts, _ in reader.messages()]
    total_sent = sum(sent['sent'].values())
    span = (max(stamps) - min(stamps)) / 1e9
    pub_rate = 3 * len(times) / (times[-1] - times[0])
    print(f'recorder {storage:7s}: {len(stamps)} of {total_sent} messages recorded '
          f'(drops {total_sent - len(stamps)}), {len(stamps) / span:,.0f} msgs/s recorded; '
          f'talker offered {pub_rate:,.0f} msgs/s')


def writer_throughput(tmp: Path, storage: str, n: int = 100_000) -> None:
    from msbs_ros.bag.storage import BagWriter
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    t = 'geometry_msgs/msg/PoseStamped'
    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import serialize_message

    data = serialize_message(PoseStamped())
    t0 = time.perf_counter()
    with BagWriter(tmp / f'w_{storage}', storage) as w:
        h = w.add_topic('/p', t, ts.generate_msgdef(t, ros_version=2)[0], ts.hash_rihs01(t))
        for i in range(n):
            w.write(h, i * 1000, data)
            if i % 5000 == 0:
                w.flush()
    dt = time.perf_counter() - t0
    print(f'BagWriter {storage:7s}: {n / dt:,.0f} msgs/s ({n} PoseStamped, flush every 5000)')


def info_time(tmp: Path) -> None:
    from msbs_ros.bag.info import format_info, read_bag_info
    from msbs_ros.bag.storage import BagWriter
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    t = 'std_msgs/msg/String'
    data = ts.serialize_cdr(ts.types[t](data='x' * 100), t)
    for name, n in (('small', 2_000), ('large', 200_000)):
        bag = tmp / f'info_{name}'
        with BagWriter(bag, 'mcap') as w:
            h = w.add_topic('/s', t, ts.generate_msgdef(t, ros_version=2)[0], ts.hash_rihs01(t))
            for i in range(n):
                w.write(h, i * 1000, data)
        samples = []
        for _ in range(5):
            t0 = time.perf_counter()
            format_info(read_bag_info(bag))
            samples.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, '-m', 'msbs_ros.cli', 'bag', 'info', str(bag)], check=True,
                       capture_output=True)
        cli = time.perf_counter() - t0
        size = sum(p.stat().st_size for p in bag.iterdir())
        print(f'bag info {name}: {n} messages, {size / 1e6:.1f} MB: in-process median '
              f'{statistics.median(samples) * 1e3:.1f} ms, CLI {cli * 1e3:.0f} ms')


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument('--count', type=int, default=5000, help='talker steps (3 messages each)')
    ap.add_argument('--rate', type=float, default=5000.0, help='talker steps per second (upper bound)')
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for domain, storage in ((50, 'mcap'), (51, 'sqlite3')):
            recorder_throughput(tmp, storage, domain, a.count, a.rate)
        for storage in ('mcap', 'sqlite3'):
            writer_throughput(tmp, storage)
        info_time(tmp)


if __name__ == '__main__':
    main()
