"""Benchmark: a SIGKILLed controller beside a realtime run, many times over (not a test: prints the figures).

    .venv/bin/python test/bench/bench_kill.py [--runs 20] [--transport udp rmw]

Each run starts ``msbs launch --mode realtime --experiment hold --record`` (the default topology), SIGKILLs the
controller once the loop runs, and reads the amplifier's own report (its log lines: the watchdog's detection
time and the time from the trip until every current is below 1 mA) and the launch's bag: the largest gap in the
recorder's reception of each periodic topic still published after the kill (the plant's pose, the measured pose,
the currents).  Goal: currents below 1 mA within 100 ms of the trip in every run, no gap over 100 ms.
``--transport rmw`` runs the same on the middleware's own transports (Fast DDS shared memory) for comparison.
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

AFTER_KILL = ('/msbs/plant/pose', '/msbs/sensor/pose', '/msbs/amplifier/currents')


def run(domain_id: int, transport: str) -> tuple[float, float, dict[str, float]]:
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain_id), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
           'MSBS_DDS_TRANSPORT': transport, 'PYTHONUNBUFFERED': '1'}
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / 'bag'
        launch = subprocess.Popen([sys.executable, '-m', 'msbs_ros.cli', 'launch', '--mode', 'realtime', '--force',
                                   '--experiment', 'hold', '--duration', '60', '--record', str(bag)], env=env,
                                  cwd=tmp, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        lines: list[str] = []
        threading.Thread(target=lambda: [lines.append(ln) for ln in launch.stdout], daemon=True).start()
        deadline = time.monotonic() + 120
        while not any('external wrenches published' in ln for ln in lines) and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)
        pid = next(int(m.group(1)) for ln in lines if (m := re.search(r'started controller \(pid (\d+)\)', ln)))
        killed = time.time()
        os.kill(pid, signal.SIGKILL)
        try:
            launch.wait(timeout=90)
        except subprocess.TimeoutExpired:
            launch.kill()
        time.sleep(0.5)
        out = ''.join(lines)
        detect = re.search(r'\[amplifier\].*no current command for ([0-9.]+) ms', out)
        ramp = re.search(r'\[amplifier\].*every current below 1 mA ([0-9.]+) ms after the trip', out)
        from rosbags.highlevel import AnyReader

        times: dict[str, list[int]] = {t: [] for t in AFTER_KILL}
        with AnyReader([bag]) as reader:
            for conn, t, _raw in reader.messages():
                if conn.topic in times and t > killed * 1e9:
                    times[conn.topic].append(t)
        gaps = {t: max((b - a for a, b in zip(v, v[1:], strict=False)), default=0) * 1e-6 for t, v in times.items()}
        return (float(detect.group(1)) if detect else float('nan'), float(ramp.group(1)) if ramp else float('nan'),
                gaps)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--runs', type=int, default=20)
    ap.add_argument('--domain-id', type=int, default=92)
    ap.add_argument('--transport', choices=('udp', 'rmw'), nargs='+', default=['udp'])
    a = ap.parse_args()
    print(f'nproc {os.cpu_count()}, load average before: {os.getloadavg()}')
    for transport in a.transport:
        ramps, worst = [], 0.0
        for i in range(a.runs):
            detect, ramp, gaps = run(a.domain_id, transport)
            ramps.append(ramp)
            worst = max(worst, *gaps.values())
            shown = ', '.join(f'{t} {g:.0f}' for t, g in gaps.items())
            print(f'{transport} run {i + 1}: watchdog {detect:.1f} ms, currents < 1 mA {ramp:.1f} ms after the trip; '
                  f'largest reception gap after the kill (ms): {shown}', flush=True)
        ok = sum(r <= 100.0 for r in ramps)
        print(f'{transport}: currents below 1 mA within 100 ms of the trip in {ok} of {len(ramps)} runs '
              f'(max {max(ramps):.1f} ms); largest reception gap {worst:.0f} ms')
    print(f'load average after: {os.getloadavg()}')


if __name__ == '__main__':
    main()
