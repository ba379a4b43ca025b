"""Benchmark: the floor of the DDS transports on this machine (not a test: prints the figures).

    .venv/bin/python test/bench/bench_transport.py [--count 3000] [--rounds 2]

A bare rclpy ping-pong between two processes (std_msgs/Header, reliable, keep last 10, EventsExecutor driven
by spin_once): round trip p50 / p99 / max and CPU per round trip, for the graph's transport (``udp``: the
shipped loopback UDPv4 profile, msbs_ros.transport) and the middleware's own (``rmw``: Fast DDS shared memory
plus UDP on the LOCALHOST range), alternated in the same minute, with the load average.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

import numpy as np


def peer(role: str, count: int) -> None:
    import rclpy
    from msbs_ros.process import make_executor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Header

    from msbs_ros import transport

    transport.configure()
    rclpy.init()
    node = rclpy.create_node(f'pingpong_{role}')
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    out = node.create_publisher(Header, f'/pp/{role}', qos)
    ex = make_executor()
    ex.add_node(node)
    got: list[float] = []
    if role == 'pong':
        node.create_subscription(Header, '/pp/ping', lambda m: out.publish(m), qos)
        end = time.monotonic() + 300
        while time.monotonic() < end and out.get_subscription_count() == 0:
            ex.spin_once(timeout_sec=0.01)
        print('READY', flush=True)
        while time.monotonic() < end and sys.stdin.readable():
            ex.spin_once(timeout_sec=0.05)
            if os.getppid() == 1:
                break
        return
    node.create_subscription(Header, '/pp/pong', lambda m: got.append(time.perf_counter()), qos)
    while out.get_subscription_count() == 0:
        ex.spin_once(timeout_sec=0.01)
    time.sleep(1.0)
    rtt = []
    cpu0 = resource.getrusage(resource.RUSAGE_SELF)
    for i in range(count + 100):
        n = len(got)
        sent = time.perf_counter()
        out.publish(Header(frame_id=str(i)))
        deadline = sent + 1.0
        while len(got) == n and time.perf_counter() < deadline:
            ex.spin_once(timeout_sec=0.001)
        if len(got) > n and i >= 100:
            rtt.append(got[-1] - sent)
    cpu1 = resource.getrusage(resource.RUSAGE_SELF)
    cpu = (cpu1.ru_utime + cpu1.ru_stime - cpu0.ru_utime - cpu0.ru_stime) / max(1, len(rtt))
    print(json.dumps({'rtt': rtt, 'cpu': cpu}), flush=True)


def pingpong(kind: str, count: int, domain_id: int) -> str:
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain_id), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
           'MSBS_DDS_TRANSPORT': kind}
    pong = subprocess.Popen([sys.executable, __file__, '--peer', 'pong'], env=env, stdout=subprocess.PIPE,
                            stdin=subprocess.PIPE, text=True)
    try:
        ping = subprocess.run([sys.executable, __file__, '--peer', 'ping', '--count', str(count)], env=env,
                              capture_output=True, text=True, timeout=600, check=True)
    finally:
        pong.kill()
        pong.wait()
    data = json.loads(ping.stdout.strip().splitlines()[-1])
    rtt = np.array(data['rtt']) * 1e3
    return (f'{kind}: round trip p50 {np.percentile(rtt, 50):.3f} ms, p99 {np.percentile(rtt, 99):.3f} ms, max '
            f'{rtt.max():.2f} ms ({len(rtt)} of {count}); ping CPU {data["cpu"] * 1e6:.0f} us per round trip')


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--peer')
    ap.add_argument('--count', type=int, default=3000)
    ap.add_argument('--rounds', type=int, default=2)
    ap.add_argument('--domain-id', type=int, default=93)
    a = ap.parse_args()
    if a.peer:
        peer(a.peer, a.count)
        return
    print(f'nproc {os.cpu_count()}, load average before: {os.getloadavg()}')
    for _ in range(a.rounds):
        for kind in ('udp', 'rmw'):
            print(pingpong(kind, a.count, a.domain_id), flush=True)
    print(f'load average after: {os.getloadavg()}')


if __name__ == '__main__':
    main()
