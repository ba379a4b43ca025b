"""Benchmark of the viewers' cost (not a test: prints the figures, asserts nothing about timing).

    .venv/bin/python test/bench/bench_scene.py [--duration S] [--repeat N] [--domain-id N]

The lockstep step experiment, free-running, side by side and interleaved (A B C A B C ...): without the scene
(``--no-scene``), with the scene (the default), and with the scene and the Foxglove live view with a WebSocket
client subscribed to every channel; the real-time factor of each (median over the repeats, and each run), the
machine's load average; and the bytes the scene adds to a bag (one recorded run: bytes per scene message, per
wall second and per simulated second).
"""
from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import numpy as np

CASES = {'no scene': ['--no-scene'], 'scene (default)': [], 'scene + --foxglove (client subscribed)': ['--foxglove']}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def subscribe_all(url: str, stop: threading.Event) -> None:
    """A Foxglove client subscribed to every advertised channel until ``stop``."""
    import websockets

    async def run() -> None:
        while not stop.is_set():
            try:
                async with websockets.connect(url, subprotocols=['foxglove.sdk.v1'], max_size=None) as ws:
                    subs = set()
                    while not stop.is_set():
                        try:
                            frame = await asyncio.wait_for(ws.recv(), timeout=0.2)
                        except TimeoutError:
                            continue
                        if isinstance(frame, str):
                            msg = json.loads(frame)
                            if msg.get('op') == 'advertise':
                                new = [{'id': ch['id'], 'channelId': ch['id']} for ch in msg['channels']
                                       if ch['id'] not in subs]
                                subs.update(s['id'] for s in new)
                                await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': new}))
            except (OSError, websockets.ConnectionClosed):
                await asyncio.sleep(0.1)
    asyncio.run(run())


def launch(extra: list[str], duration: float, domain_id: int, record: Path | None = None) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        result = Path(tmp) / 'r.npz'
        argv = [sys.executable, '-m', 'msbs_ros.cli', 'launch', '--mode', 'lockstep', '--experiment', 'step',
                '--duration', str(duration), '--domain-id', str(domain_id), '--result', str(result)]
        stop, client = threading.Event(), None
        if '--foxglove' in extra:
            port = free_port()
            extra = [*extra, str(port)]
            client = threading.Thread(target=subscribe_all, args=(f'ws://127.0.0.1:{port}', stop), daemon=True)
            client.start()
        if record is not None:
            argv += ['--record', str(record)]
        env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
        try:
            proc = subprocess.run([*argv, *extra], env=env, capture_output=True, text=True, timeout=900, check=False)
        finally:
            stop.set()
            if client is not None:
                client.join(timeout=5)
        if proc.returncode != 0:
            raise SystemExit(f'launch {extra} failed ({proc.returncode}):\n{proc.stdout[-3000:]}{proc.stderr[-2000:]}')
        with np.load(result) as data:
            return float(data['real_time_factor'])


def scene_bytes(bag: Path, duration: float) -> str:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    sizes, stamps = [], []
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == '/msbs/scene']
        for _, t, raw in reader.messages(connections=conns):
            sizes.append(len(raw))
            stamps.append(t)
    if len(sizes) < 2:
        return 'no scene messages recorded'
    wall = (stamps[-1] - stamps[0]) * 1e-9  # receive times: the recorder's clock
    return (f'{len(sizes)} scene messages, {np.mean(sizes):.0f} B each; {sum(sizes) / duration / 1e3:.1f} kB per '
            f'simulated second; {np.mean(sizes) * 30 / 1e3:.1f} kB per wall second at the default 30 Hz '
            f'(recorder clock span {wall:.2f} s)')


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--duration', type=float, default=5.0)
    ap.add_argument('--repeat', type=int, default=3)
    ap.add_argument('--domain-id', type=int, default=91)
    args = ap.parse_args()
    print(f'load average before: {os.getloadavg()}')
    rtf: dict[str, list[float]] = {name: [] for name in CASES}
    for _ in range(args.repeat):
        for name, extra in CASES.items():
            rtf[name].append(launch(extra, args.duration, args.domain_id))
    print(f'lockstep step experiment, {args.duration:g} s, {args.repeat} interleaved runs each')
    base = np.median(rtf['no scene'])
    for name, values in rtf.items():
        med = np.median(values)
        print(f'  {name:42s} real-time factor median {med:.3f} ({(med / base - 1) * 100:+.1f} %), runs '
              + ', '.join(f'{v:.3f}' for v in values))
    print(f'load average after: {os.getloadavg()}')
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / 'bag'
        launch([], args.duration, args.domain_id, record=bag)
        print('bag: ' + scene_bytes(bag, args.duration))


if __name__ == '__main__':
    main()
