"""Benchmark: an outside observer beside a realtime run, as a user starts one from another shell (not a test).

    .venv/bin/python test/bench/bench_observers.py [--duration S] [--runs N] [--transport udp|rmw] [--hog]

Each run starts ``msbs launch --mode realtime --experiment hold`` (the default topology and priority) and, once
the loop is running, ``msbs bag record --all`` as a separate process at normal priority (no launcher ties it to
the launch).  After ``--duration`` s the recorder is SIGKILLed, its bag reindexed, and the figures printed: per
chain topic the messages recorded against the periods the plant ran in the recorder's lifetime (goal >= 99 %),
how far the bag's last message lies before the kill (goal <= 1 s), the largest gap in the recorder's reception
of the pose, and the launch's deadline-met fraction; beside them the load average.  ``--transport rmw`` runs
everything on the middleware's own transports (Fast DDS shared memory) for comparison.
"""
from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

CHAIN = ('/msbs/plant/pose', '/msbs/sensor/pose', '/msbs/controller/current_command', '/msbs/amplifier/currents',
         '/clock')


def run(duration: float, domain_id: int, transport: str) -> str:
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain_id), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
           'MSBS_DDS_TRANSPORT': transport, 'PYTHONUNBUFFERED': '1'}
    with tempfile.TemporaryDirectory() as tmp:
        launch = subprocess.Popen([sys.executable, '-m', 'msbs_ros.cli', 'launch', '--mode', 'realtime', '--force',
                                   '--experiment', 'hold', '--duration', str(duration + 30)], env=env, cwd=tmp,
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        lines: list[str] = []
        threading.Thread(target=lambda: [lines.append(ln) for ln in launch.stdout], daemon=True).start()
        deadline = time.monotonic() + 120
        while not any('external wrenches published' in ln for ln in lines) and time.monotonic() < deadline:
            time.sleep(0.05)
        bag = Path(tmp) / 'outside'
        rec = subprocess.Popen([sys.executable, '-m', 'msbs_ros.cli', 'bag', 'record', '--all', '-o', str(bag)],
                               env=env, cwd=tmp, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        said: list[str] = []
        threading.Thread(target=lambda: [said.append(ln) for ln in rec.stderr], daemon=True).start()
        deadline = time.monotonic() + 60
        while not any('Recording to' in ln for ln in said) and time.monotonic() < deadline:
            time.sleep(0.02)
        started = time.time()
        time.sleep(duration)
        killed = time.time()
        rec.send_signal(signal.SIGKILL)
        rec.wait()
        if not bag.exists():
            raise SystemExit(f'the recorder made no bag: {"".join(said)[-2000:]}')
        launch.send_signal(signal.SIGINT)
        try:
            launch.wait(timeout=60)
        except subprocess.TimeoutExpired:
            launch.kill()
        fixed = subprocess.run([sys.executable, '-m', 'msbs_ros.cli', 'bag', 'reindex', str(bag)], env=env,
                               capture_output=True, text=True, timeout=300, check=False)
        if fixed.returncode != 0:
            raise SystemExit(f'reindex failed: {fixed.stdout[-1000:]}{fixed.stderr[-1000:]}')
        from rosbags.highlevel import AnyReader

        counts = {t: 0 for t in CHAIN}
        pose_times: list[int] = []
        last = 0
        with AnyReader([bag]) as reader:
            for conn, t, _raw in reader.messages():
                last = max(last, t)
                if conn.topic in counts:
                    counts[conn.topic] += 1
                if conn.topic == '/msbs/plant/pose':
                    pose_times.append(t)
        out = ''.join(lines)
        met = re.findall(r'deadline-met fraction = ([0-9.]+)', out)
        periods = (killed - started) * 1000.0  # the plant runs one period per ms of wall time
        gaps = max((b - a for a, b in zip(pose_times, pose_times[1:], strict=False)), default=0) * 1e-6
        shares = ', '.join(f'{t} {100.0 * n / periods:.1f} %' for t, n in counts.items())
        return (f'recorded over {killed - started:.1f} s: {shares}; bag ends {killed - last * 1e-9:.2f} s before '
                f'the kill; largest pose reception gap {gaps:.0f} ms; launch deadline-met '
                f'{met[-1] if met else "?"}')


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--duration', type=float, default=10.0)
    ap.add_argument('--runs', type=int, default=3)
    ap.add_argument('--domain-id', type=int, default=91)
    ap.add_argument('--transport', choices=('udp', 'rmw'), nargs='+', default=['udp', 'rmw'])
    ap.add_argument('--hog', action='store_true', help="with `taskset -c 0 python3 -c 'while True: pass'` running")
    a = ap.parse_args()
    print(f'nproc {os.cpu_count()}, load average before: {os.getloadavg()}')
    hog = subprocess.Popen(['taskset', '-c', '0', sys.executable, '-c', 'while True: pass']) if a.hog else None
    try:
        for transport in a.transport:
            for i in range(a.runs):
                print(f'{transport} run {i + 1}: {run(a.duration, a.domain_id, transport)}', flush=True)
    finally:
        if hog is not None:
            hog.kill()
    print(f'load average after: {os.getloadavg()}')


if __name__ == '__main__':
    main()
