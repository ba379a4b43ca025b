"""Benchmark of the ROS graph (not a test: prints figures, asserts nothing about timing).

    .venv/bin/python test/bench/bench_graph.py [--duration S] [--domain-id N] [--only realtime|lockstep|ring]
        [--clock-every 1,10] [--params FILE]

realtime at the configured control rate (1 kHz): fraction of control periods on time (the currents computed from
a state reached the plant before its next tick), period jitter p50/p99 (|wall period - dt| of the controller's
steps), plant tick lateness, sample -> applied-current latency p50/p99 (state published -> currents from it
received by the plant); lockstep: real-time factor (simulated s per wall s), with /clock every period and every
10 periods; and the floor of the environment, a bare 4-process ring (EventsExecutor) free-running and ticked at
1 kHz.  Targets of issue 4: >= 99.9 % on time, latency p99 <= 1 ms, lockstep >= 1.5x.  ``--priority N`` runs
every process (nodes and ring) under SCHED_FIFO N, as a rig's control chain would run.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def launch(mode: str, duration: float, domain_id: int, params: str | None = None) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        result = Path(tmp) / 'r.npz'
        argv = [sys.executable, '-m', 'msbs_ros.cli', 'launch', '--mode', mode, '--experiment', 'hold',
                '--duration', str(duration), '--domain-id', str(domain_id), '--result', str(result)]
        if params:
            p = Path(tmp) / 'p.yaml'
            p.write_text(params)
            argv += ['--params', str(p)]
        env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
        t0 = time.monotonic()
        proc = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=600, check=False)
        wall = time.monotonic() - t0
        if proc.returncode != 0:
            raise SystemExit(f'{mode} launch failed ({proc.returncode}):\n{proc.stdout[-3000:]}{proc.stderr[-2000:]}')
        with np.load(result) as data:
            out = {'diag': json.loads(str(data['diagnostics'])), 'periods': len(data['t']),
                   'rtf': float(data['real_time_factor']), 'launch_wall': wall}
    return out


RING_SIZE = 4


def ring_node(index: int, mode: str, duration: float, out: str, priority: int = 0) -> int:
    """One process of the bare ring: node i republishes /ring_i on /ring_{i+1}; node 0 starts, times and reports.

    mode 'free': node 0 sends the next message as soon as the previous one is back (traversals per second, the
    lockstep floor; lockstep QoS).  mode 'timed': node 0 sends one message per 1 kHz tick of a drift-free
    wall-clock schedule in its spin loop, like the realtime plant (sensor-data QoS), and counts a period on time
    when its message is back before the next tick; latency = back - sent.
    """
    import rclpy
    from msbs_ros.nodes.base import make_executor
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from std_msgs.msg import Header

    from msbs_ros import qos

    rclpy.init(args=[])
    node = Node(f'ring{index}')
    profile = qos.LOCKSTEP if mode == 'free' else qos.SENSOR_DATA
    pub = node.create_publisher(Header, f'/ring_{(index + 1) % RING_SIZE}', profile)
    state = {'sent': 0, 'back': 0, 'lat': [], 'on_time': 0, 'late': 0, 'last_back': -1}
    msg = Header()

    def send(k: int) -> None:
        t = time.perf_counter_ns()
        msg.stamp.sec, msg.stamp.nanosec = divmod(t, 10**9)
        msg.frame_id = str(k)
        pub.publish(msg)
        state['sent'] += 1

    def on_msg(m: Header) -> None:
        if index != 0:
            pub.publish(m)
            return
        now = time.perf_counter_ns()
        state['lat'].append((now - (m.stamp.sec * 10**9 + m.stamp.nanosec)) * 1e-9)
        state['back'] += 1
        state['last_back'] = int(m.frame_id)
        if mode == 'free' and now < state['t_end']:
            send(state['back'])

    node.create_subscription(Header, f'/ring_{index}', on_msg, profile)
    ex = make_executor()
    ex.add_node(node)
    if priority:
        from msbs_ros.nodes.base import set_realtime_priority
        set_realtime_priority(priority)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and (pub.get_subscription_count() == 0 or node.count_publishers(
            f'/ring_{index}') == 0):
        ex.spin_once(timeout_sec=0.02)
    if index != 0:
        end = time.monotonic() + duration + 10
        try:
            while rclpy.ok() and time.monotonic() < end and node.count_publishers(f'/ring_{index}') > 0:
                ex.spin_once(timeout_sec=0.1)
        except (ExternalShutdownException, KeyboardInterrupt):
            pass
        return 0
    t0 = time.monotonic()
    while time.monotonic() < t0 + 1.0:  # let the ring settle (every hop matched)
        ex.spin_once(timeout_sec=0.01)
    state['t_end'] = time.perf_counter_ns() + int(duration * 1e9)
    start = time.monotonic()
    if mode == 'free':
        send(0)
        while time.monotonic() < start + duration + 1.0:
            ex.spin_once(timeout_sec=0.05)
    else:
        dt, nxt, k, tick_err = 1e-3, time.monotonic(), 0, []
        while time.monotonic() < start + duration:
            now = time.monotonic()
            if now >= nxt:
                if k:
                    if state['last_back'] == k - 1:
                        state['on_time'] += 1
                    else:
                        state['late'] += 1
                tick_err.append(now - nxt)
                nxt += dt
                if now - nxt > 2 * dt:
                    nxt = now + dt
                send(k)
                k += 1
            ex.spin_once(timeout_sec=max(0.0, min(0.1, nxt - time.monotonic())))
        state['tick_err'] = tick_err
    wall = time.monotonic() - start
    lat = np.array(state['lat'])
    res = {'mode': mode, 'wall': wall, 'sent': state['sent'], 'back': state['back'],
           'lat_p50_ms': float(np.percentile(lat, 50) * 1e3), 'lat_p99_ms': float(np.percentile(lat, 99) * 1e3)}
    if mode == 'free':
        res['traversals_per_s'] = state['back'] / duration
    else:
        res['on_time'] = state['on_time'] / max(1, state['on_time'] + state['late'])
        res['tick_err_p99_ms'] = float(np.percentile(state['tick_err'], 99) * 1e3)
    Path(out).write_text(json.dumps(res))
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def ring(duration: float, domain_id: int, priority: int = 0) -> None:
    """The environment's floor: a bare 4-process rclpy ring (EventsExecutor), free-running and 1 kHz-timed."""
    env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_DOMAIN_ID': str(domain_id)}
    for mode in ('free', 'timed'):
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / 'ring.json'
            procs = [subprocess.Popen([sys.executable, __file__, '--ring-node', str(i), '--ring-mode', mode,
                                       '--duration', str(duration), '--ring-out', str(out),
                                       '--priority', str(priority)], env=env)
                     for i in range(RING_SIZE)]
            try:
                procs[0].wait(timeout=duration + 60)
            finally:
                for p in procs:
                    if p.poll() is None:
                        p.terminate()
                for p in procs:
                    try:
                        p.wait(timeout=10)
                    except subprocess.TimeoutExpired:
                        p.kill()
            r = json.loads(out.read_text())
        if mode == 'free':
            print(f'floor, bare 4-process ring, free-running (lockstep QoS): {r["traversals_per_s"]:.0f} traversals/s '
                  f'(= {r["traversals_per_s"] / 1000:.2f}x real time at 1 kHz with one traversal per period), '
                  f'traversal p50 {r["lat_p50_ms"]:.3f} ms, p99 {r["lat_p99_ms"]:.3f} ms')
        else:
            print(f'floor, bare 4-process ring, 1 kHz ticks (sensor-data QoS): on time {r["on_time"]:.5f}, '
                  f'traversal p50 {r["lat_p50_ms"]:.3f} ms, p99 {r["lat_p99_ms"]:.3f} ms, '
                  f'tick lateness p99 {r["tick_err_p99_ms"]:.3f} ms')


def main() -> None:
    if '--ring-node' in sys.argv:
        ap = argparse.ArgumentParser()
        ap.add_argument('--ring-node', type=int)
        ap.add_argument('--ring-mode')
        ap.add_argument('--duration', type=float)
        ap.add_argument('--ring-out')
        ap.add_argument('--priority', type=int, default=0)
        a = ap.parse_args()
        raise SystemExit(ring_node(a.ring_node, a.ring_mode, a.duration, a.ring_out, a.priority))
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--duration', type=float, default=10.0, help='seconds per run (default 10)')
    ap.add_argument('--domain-id', type=int, default=90)
    ap.add_argument('--only', choices=('realtime', 'lockstep', 'ring'), help='run one part only')
    ap.add_argument('--clock-every', default='1,10', help='lockstep: /clock every N periods, comma list')
    ap.add_argument('--params', help='extra ROS params YAML (text is merged into every launch)')
    ap.add_argument('--priority', type=int, default=0,
                    help='SCHED_FIFO priority for every process (nodes: the realtime_priority parameter); 0: none')
    args = ap.parse_args()
    extra = Path(args.params).read_text() if args.params else ''
    if args.priority:
        extra = merge(extra, ''.join(f'{n}:\n  ros__parameters:\n    realtime_priority: {args.priority}\n'
                                     for n in ('plant', 'laser_sensor', 'controller', 'amplifier',
                                               'experiment_driver')))
    print(f'load average before: {os.getloadavg()}')
    if args.only in (None, 'ring'):
        ring(args.duration, args.domain_id, args.priority)
    if args.only in (None, 'realtime'):
        realtime(args, extra)
    if args.only in (None, 'lockstep'):
        for every in (int(v) for v in args.clock_every.split(',')):
            ls = launch('lockstep', args.duration, args.domain_id,
                        merge(extra, f'plant:\n  ros__parameters:\n    clock_every: {every}\n'))
            print(f'lockstep {args.duration:g} s, /clock every {every} period(s): real-time factor {ls["rtf"]:.3f} '
                  f'(plant: {ls["diag"].get("plant: health", {}).get("real-time factor", "-")}), '
                  f'{ls["periods"]} periods, launch wall {ls["launch_wall"]:.1f} s')
    print(f'load average after: {os.getloadavg()}')


def merge(a: str, b: str) -> str:
    """Two ROS params YAML texts -> one (node sections merged)."""
    import yaml

    out: dict = {}
    for text in (a, b):
        for node, sec in (yaml.safe_load(text) or {}).items():
            out.setdefault(node, {}).setdefault('ros__parameters', {}).update(sec.get('ros__parameters', {}))
    return yaml.safe_dump(out) if out else ''


def realtime(args, extra: str) -> None:
    rt = launch('realtime', args.duration, args.domain_id, extra or None)
    plant, ctrl = rt['diag'].get('plant: health', {}), rt['diag'].get('controller: health', {})
    sensor = rt['diag'].get('laser_sensor: health', {})
    print(f'realtime {args.duration:g} s at 1 kHz ({rt["periods"]} poses recorded by the driver)')
    for label, d, key in (('on-time fraction', plant, 'on-time fraction'),
                          ('control rate [Hz]', ctrl, 'control rate [Hz]'),
                          ('period jitter p50 [ms]', ctrl, 'period jitter p50 [ms]'),
                          ('period jitter p99 [ms]', ctrl, 'period jitter p99 [ms]'),
                          ('plant tick lateness p50 [ms]', plant, 'tick lateness p50 [ms]'),
                          ('plant tick lateness p99 [ms]', plant, 'tick lateness p99 [ms]'),
                          ('sample -> current latency p50 [ms]', plant, 'state -> currents latency p50 [ms]'),
                          ('sample -> current latency p99 [ms]', plant, 'state -> currents latency p99 [ms]'),
                          ('  of it plant -> sensor p50 [ms]', sensor, 'pose arrival latency p50 [ms]'),
                          ('  of it plant -> sensor p99 [ms]', sensor, 'pose arrival latency p99 [ms]'),
                          ('periods late', plant, 'periods late'), ('ticks skipped', plant, 'ticks skipped')):
        print(f'  {label:36s} {d.get(key, "-")}')


if __name__ == '__main__':
    main()
