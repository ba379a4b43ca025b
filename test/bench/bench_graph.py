"""Benchmark of the ROS graph (not a test: prints figures, asserts nothing about timing).

    .venv/bin/python test/bench/bench_graph.py [--duration S] [--domain-id N]

realtime at the configured control rate (1 kHz): fraction of control periods on time (the currents computed from
a state reached the plant before its next tick), period jitter p50/p99 (|wall period - dt| of the controller's
steps), plant tick lateness, sample -> applied-current latency p50/p99 (state published -> currents from it
received by the plant); lockstep: real-time factor (simulated s per wall s), with /clock every period and every
10 periods.  Targets of issue 4: >= 99.9 % on time, latency p99 <= 1 ms, lockstep >= 1.5x.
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--duration', type=float, default=10.0, help='seconds per run (default 10)')
    ap.add_argument('--domain-id', type=int, default=90)
    args = ap.parse_args()
    print(f'load average before: {os.getloadavg()}')
    rt = launch('realtime', args.duration, args.domain_id)
    plant, ctrl = rt['diag'].get('plant: health', {}), rt['diag'].get('controller: health', {})
    print(f'realtime {args.duration:g} s at 1 kHz ({rt["periods"]} poses recorded by the driver)')
    for label, d, key in (('on-time fraction', plant, 'on-time fraction'),
                          ('control rate [Hz]', ctrl, 'control rate [Hz]'),
                          ('period jitter p50 [ms]', ctrl, 'period jitter p50 [ms]'),
                          ('period jitter p99 [ms]', ctrl, 'period jitter p99 [ms]'),
                          ('plant tick lateness p50 [ms]', plant, 'tick lateness p50 [ms]'),
                          ('plant tick lateness p99 [ms]', plant, 'tick lateness p99 [ms]'),
                          ('sample -> current latency p50 [ms]', plant, 'state -> currents latency p50 [ms]'),
                          ('sample -> current latency p99 [ms]', plant, 'state -> currents latency p99 [ms]'),
                          ('periods late', plant, 'periods late'), ('ticks skipped', plant, 'ticks skipped')):
        print(f'  {label:36s} {d.get(key, "-")}')
    for every in (1, 10):
        ls = launch('lockstep', args.duration, args.domain_id,
                    f'plant:\n  ros__parameters:\n    clock_every: {every}\n')
        print(f'lockstep {args.duration:g} s, /clock every {every} period(s): real-time factor {ls["rtf"]:.3f} '
              f'(plant: {ls["diag"].get("plant: health", {}).get("real-time factor", "-")}), '
              f'{ls["periods"]} periods, launch wall {ls["launch_wall"]:.1f} s')
    print(f'load average after: {os.getloadavg()}')


if __name__ == '__main__':
    main()
