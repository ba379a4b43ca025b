"""Benchmark of the ROS graph's timing (not a test: prints the figures, asserts nothing about timing).

    .venv/bin/python test/bench/bench_graph.py [--duration S] [--hold S] [--only NAME ...]

One run prints, side by side with the machine's load average: realtime deadline-met fraction and currents
lateness at 1 kHz idle and with a CPU hog pinned to core 0 (default topology and priority, the same without the
CPU wake-up latency hold, and the 4-process graph at normal priority for comparison); realtime vs lockstep of
the same seed (first miss, first difference); lockstep real-time factor free-running and paced at R = 1; the
time from a SIGSTOPped controller to the launch's non-zero exit; the time each child of a SIGKILLed launcher
takes to end; a second graph on the same domain; and the floor of the environment, a bare 4-process ring.
``--hold 60`` adds the 60 s realtime hold under the hog.  ``--only cost``: the CPU per simulated period of every
topology in both modes beside the bare ping-pong and ring floors of the same run.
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
    from msbs_ros.process import make_executor
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from std_msgs.msg import Header

    from msbs_ros import qos

    rclpy.init(args=[])
    node = Node(f'ring{index}')
    profile = qos.LOCKSTEP if mode == 'free' else qos.REALTIME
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
        from msbs_ros.process import set_realtime_priority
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
    ap.add_argument('--hold', type=float, default=0.0, help='also the realtime hold of this many s under the hog')
    ap.add_argument('--domain-id', type=int, default=90)
    parts = ('realtime', 'equality', 'lockstep', 'stall', 'orphans', 'domain', 'ring', 'cost')
    ap.add_argument('--only', nargs='+', choices=parts, default=parts, help='the parts to run')
    args = ap.parse_args()
    print(f'load average before: {os.getloadavg()}')
    d = args.domain_id
    if 'realtime' in args.only:
        for hog in (False, True):
            variants = {', default (composed, SCHED_FIFO 10, CPU wake-up latency held at 0 us)': [],
                        ', composed, SCHED_FIFO 10, CPU latency not held': ['--no-cpu-latency-hold'],
                        ', 4 processes, normal priority': ['--rig', 'nodes', '--realtime-priority', '0']}
            for name, extra in variants.items():
                with cpu_hog(hog):
                    r = launch_run(['--mode', 'realtime', *extra], args.duration, d)
                print_realtime(('hog on core 0' if hog else 'idle') + name, r)
        if args.hold:
            with cpu_hog(True):
                r = launch_run(['--mode', 'realtime'], args.hold, d)
            print_realtime(f'{args.hold:g} s hold, hog on core 0, default', r)
    if 'equality' in args.only:
        lock = launch_run(['--mode', 'lockstep', '--experiment', 'step', '--seed', '3'], args.duration, d)
        rt = launch_run(['--mode', 'realtime', '--experiment', 'step', '--seed', '3', '--force'], args.duration, d)
        miss = rt['diag'].get('plant: health', {}).get('first deadline miss at t [s]', '?')
        ka, kb = np.rint(lock['t'] * 1e3).astype(int), np.rint(rt['t'] * 1e3).astype(int)
        common, ia, ib = np.intersect1d(ka, kb, return_indices=True)
        diff = np.nonzero(np.any(lock['pose'][ia] != rt['pose'][ib], axis=1))[0]
        parted = f'{common[diff[0]] * 1e-3:.3f} s' if len(diff) else 'never (bit-equal)'
        print(f'realtime vs lockstep, step, seed 3, {args.duration:g} s: first deadline miss {miss}, trajectories '
              f'part at {parted} (exit codes {lock["code"]}, {rt["code"]})')
    if 'lockstep' in args.only:
        for rtf in (0, 1):
            r = launch_run(['--mode', 'lockstep', '--rtf', str(rtf)], args.duration, d)
            print(f'lockstep R = {rtf}: achieved real-time factor {r["rtf"]:.4f} ({r["periods"]} periods)')
    if 'stall' in args.only:
        print(f'SIGSTOPped controller in lockstep: non-zero exit ({stall_exit(d)})')
    if 'orphans' in args.only:
        for mode in ('lockstep', 'realtime'):
            print(f'SIGKILLed launcher ({mode}, recording): children gone after {orphans_exit(d, mode)}')
    if 'domain' in args.only:
        print(f'second graph on the same domain: {second_graph(d)}')
    if 'ring' in args.only:
        ring(args.duration, d, 0)
    if 'cost' in args.only:
        cost(args.duration, d)
    print(f'load average after: {os.getloadavg()}')


class cpu_hog:  # noqa: N801 - a context manager used like a function
    """``python3 -c 'while True: pass'`` pinned to core 0 while the block runs (when ``on``)."""

    def __init__(self, on: bool) -> None:
        self.on, self.proc = on, None

    def __enter__(self):
        if self.on:
            self.proc = subprocess.Popen(['taskset', '-c', '0', sys.executable, '-c', 'while True: pass'])
        return self

    def __exit__(self, *exc):
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait()


def launch_run(extra: list[str], duration: float, domain_id: int, env_extra: dict | None = None) -> dict:
    """``msbs launch EXTRA --experiment hold`` (unless EXTRA names one) -> diagnostics, trajectory, exit code."""
    with tempfile.TemporaryDirectory() as tmp:
        result = Path(tmp) / 'r.npz'
        exp = [] if '--experiment' in extra else ['--experiment', 'hold']
        argv = [sys.executable, '-m', 'msbs_ros.cli', 'launch', *extra, *exp, '--duration', str(duration),
                '--domain-id', str(domain_id), '--result', str(result)]
        env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', **(env_extra or {})}
        proc = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=1200, check=False, cwd=tmp)
        import re

        if not result.is_file():
            refused = re.search(r'msbs launch: error: \S+: (realtime preflight: .*)', proc.stderr)
            if proc.returncode == 2 and refused:  # the machine cannot hold it now: a figure, not a failure
                return {'refused': refused.group(1), 'code': 2, 'diag': {}, 'lost': ''}
            raise SystemExit(f'launch {extra} failed ({proc.returncode}):\n{proc.stdout[-3000:]}{proc.stderr[-2000:]}')

        cost = re.search(r'CPU per simulated period \[ms\].*?total ([0-9.]+); (.*)', proc.stdout)
        startup = re.search(r'start-up to the first period: ([0-9.]+) s', proc.stdout)
        with np.load(result) as data:
            return {'diag': json.loads(str(data['diagnostics'])), 'periods': len(data['t']), 't': data['t'],
                    'pose': data['pose'], 'rtf': float(data['real_time_factor']), 'code': proc.returncode,
                    'lost': str(data['touchdown']) if 'touchdown' in data.files else '',
                    'cpu_ms': float(cost.group(1)) if cost else float('nan'), 'cpu_by': cost.group(2) if cost else '',
                    'startup': float(startup.group(1)) if startup else float('nan')}


def cost(duration: float, domain_id: int) -> None:
    """CPU per simulated period of every topology in both modes (the launcher's own figure, user + system from
    /proc, start-up excluded), lockstep also marginal (two run lengths: the difference of CPU over the difference
    of periods), beside the floors measured in the same run: the bare ping-pong and the bare ring."""
    sys.path.insert(0, str(Path(__file__).parent))
    from bench_transport import pingpong

    print('floor, ' + pingpong('udp', 2000, domain_id))
    ring(min(duration, 5.0), domain_id, 0)
    short = max(1.0, duration / 3)
    for rig in ('nodes', 'composed', 'single'):
        a = launch_run(['--mode', 'lockstep', '--rig', rig], short, domain_id)
        b = launch_run(['--mode', 'lockstep', '--rig', rig], duration, domain_id)
        marginal = (b['cpu_ms'] * b['periods'] - a['cpu_ms'] * a['periods']) / max(1, b['periods'] - a['periods'])
        print(f'cost, lockstep --rig {rig}: CPU per period {b["cpu_ms"]:.3f} ms over {b["periods"]} periods, '
              f'marginal {marginal:.3f} ms ({a["periods"]} -> {b["periods"]} periods); real-time factor '
              f'{b["rtf"]:.3f}; start-up to first period {b["startup"]:.2f} s; by process: {b["cpu_by"]}')
    for rig in ('composed', 'single'):  # the in-process hand-over against every message through DDS
        for value in ('0', '1'):
            r = launch_run(['--mode', 'lockstep', '--rig', rig], duration, domain_id, {'MSBS_IN_PROCESS': value})
            print(f'cost, lockstep --rig {rig}, MSBS_IN_PROCESS={value}: CPU per period {r["cpu_ms"]:.3f} ms; '
                  f'real-time factor {r["rtf"]:.3f}; by process: {r["cpu_by"]}')
    for rig in ('composed', 'nodes', 'single', 'emulated', 'device'):  # the last two: the hardware-interface node
        r = launch_run(['--mode', 'realtime', '--rig', rig, '--force'], duration, domain_id)
        plant = r['diag'].get('plant: health') or r['diag'].get('rig: health', {})
        met, late = plant.get('deadline-met fraction', '-'), plant.get('currents lateness p99 [ms]', '-')
        print(f'cost, realtime --rig {rig}: CPU per period {r["cpu_ms"]:.3f} ms over {r["periods"]} periods; '
              f'deadline-met {met}; currents lateness p99 {late} ms; start-up {r["startup"]:.2f} s; exit '
              f'{r["code"]}; by process: {r["cpu_by"]}')


def print_realtime(label: str, r: dict) -> None:
    if 'refused' in r:
        print(f'realtime, {label}: exit 2, refused: {r["refused"]}')
        return
    plant = r['diag'].get('plant: health', {})
    amp = r['diag'].get('amplifier: health', {})
    keys = ('deadline-met fraction', 'currents lateness p50 [ms]', 'currents lateness p99 [ms]',
            'currents lateness max [ms]', 'first deadline miss at t [s]', 'schedule slips', 'real-time factor',
            'preflight round trip p99 [ms]')
    print(f'realtime, {label}: exit {r["code"]}, ' + ', '.join(f'{k} {plant.get(k, "-")}' for k in keys)
          + f', watchdog trips {amp.get("watchdog trips", 0)}' + (f', MODEL LOST: {r["lost"]}' if r['lost'] else ''))


def stall_exit(domain_id: int) -> str:
    import re
    import signal

    proc = subprocess.Popen([sys.executable, '-m', 'msbs_ros.cli', 'launch', '--mode', 'lockstep', '--experiment',
                             'hold', '--duration', '600', '--domain-id', str(domain_id)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env={**os.environ,
                                                                      'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'})
    pid = None
    for line in proc.stdout:
        m = re.search(r'started controller \(pid (\d+)\)', line)
        pid = int(m.group(1)) if m else pid
        if 'published' in line:
            break
    time.sleep(1.0)
    os.kill(pid, signal.SIGSTOP)
    t0 = time.monotonic()
    out = proc.communicate(timeout=120)[0]
    took = time.monotonic() - t0
    try:
        os.kill(pid, signal.SIGCONT)  # if it is still there
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    said = next((ln for ln in out.splitlines() if ln.startswith('msbs launch')), '')
    return f'{took:.2f} s after SIGSTOP, exit {proc.returncode}: {said}'


def orphans_exit(domain_id: int, mode: str) -> str:
    """SIGKILL ``msbs launch`` once its loop runs (recording); the s from the kill until each child is gone."""
    import re
    import signal
    import threading

    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.Popen([sys.executable, '-m', 'msbs_ros.cli', 'launch', '--mode', mode, '--experiment',
                                 'hold', '--duration', '60', '--record', str(Path(tmp) / 'bag'), '--domain-id',
                                 str(domain_id)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                cwd=tmp, env={**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'})
        pids: dict[str, int] = {}
        for line in proc.stdout:
            m = re.search(r'started (\S+) \(pid (\d+)\)', line)
            if m:
                pids[m.group(1)] = int(m.group(2))
            if 'setpoints' in line and 'external wrenches published' in line:
                break
        threading.Thread(target=lambda: proc.stdout.read(), daemon=True).start()
        time.sleep(1.0)
        proc.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        gone: dict[str, float] = {}
        while len(gone) < len(pids) and time.monotonic() - killed < 10:
            for name, pid in pids.items():
                stat = Path(f'/proc/{pid}/stat')
                if name not in gone and (not stat.exists() or stat.read_text().split()[2] == 'Z'):
                    gone[name] = time.monotonic() - killed
            time.sleep(0.005)
        proc.wait()
        for name, pid in pids.items():
            if name not in gone:
                os.kill(pid, signal.SIGKILL)
        times = ', '.join(f'{n} {t:.2f}' for n, t in sorted(gone.items(), key=lambda x: x[1]))
        left = [n for n in pids if n not in gone]
        return f'{times} s' + (f'; still alive after 10 s: {", ".join(left)}' if left else '')


def second_graph(domain_id: int) -> str:
    import signal

    env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    first = subprocess.Popen([sys.executable, '-m', 'msbs_ros.cli', 'launch', '--mode', 'lockstep', '--domain-id',
                              str(domain_id)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    for line in first.stdout:
        if 'started amplifier' in line:
            break
    second = subprocess.run([sys.executable, '-m', 'msbs_ros.cli', 'launch', '--mode', 'lockstep', '--experiment',
                             'hold', '--duration', '1', '--domain-id', str(domain_id)], capture_output=True,
                            text=True, env=env, timeout=120)
    first.send_signal(signal.SIGINT)
    first.communicate(timeout=60)
    said = next((ln for ln in second.stderr.splitlines() if ln.startswith('msbs launch')), '')
    return f'exit {second.returncode}: {said}'


def merge(a: str, b: str) -> str:
    """Two ROS params YAML texts -> one (node sections merged)."""
    import yaml

    out: dict = {}
    for text in (a, b):
        for node, sec in (yaml.safe_load(text) or {}).items():
            out.setdefault(node, {}).setdefault('ros__parameters', {}).update(sec.get('ros__parameters', {}))
    return yaml.safe_dump(out) if out else ''


if __name__ == '__main__':
    main()
