"""Benchmark of the bag tools (prints figures; not a test).

1. Main job side by side: ``msbs launch --mode lockstep --experiment step`` without and with ``--record``,
   alternating, ``--rounds`` each: real-time factor of each run, the ratio, and the CPU seconds of each process
   (sampled from /proc), so the cost of recording shows where it lands.
2. Recorder start-up: process start to the "Recording to" line, on an idle graph (median of ``--startups``).
3. SIGKILL loss: a recorder killed while a talker publishes at 1 kHz: wall time between the last message kept
   (after reindex) and the kill.
4. ``reindex`` peak RSS on a 10 MB and a 1 GB bag cut short as a kill leaves it (``--big-mb`` to change 1 GB).
5. Writer throughput (no ROS): mcap (no compression, zstd, lz4) and sqlite3, messages per second.
6. Recorder throughput with the test talker as fast as it goes; ``msbs bag info`` time on a small and a large bag.

Run: ``.venv/bin/python test/bench/bench_bag.py [--rounds N] [--only main,startup,kill,reindex,writer,recorder]``
(ROS domain ids 50-53 used).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
TALKER = HERE.parent / 'msbs_testing' / 'talker.py'
STARTED = re.compile(r'\[launch\] started (\S+) \(pid (\d+)\)')
TICK = os.sysconf('SC_CLK_TCK')


def env(domain: int) -> dict[str, str]:
    e = dict(os.environ)
    e.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    return e


def cpu_seconds(pid: int) -> float | None:
    """utime + stime of ``pid`` (s), None once it is gone."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / TICK


def main_job(tmp: Path, record: bool, domain: int) -> tuple[float, dict[str, float]]:
    """One lockstep step run: (real-time factor, CPU seconds per process)."""
    import numpy as np

    result = tmp / f'r_{record}_{time.monotonic_ns()}.npz'
    argv = [sys.executable, '-m', 'msbs_ros.cli', 'launch', '--mode', 'lockstep', '--experiment', 'step',
            '--domain-id', str(domain), '--result', str(result)]
    if record:
        argv += ['--record', str(tmp / f'bag_{time.monotonic_ns()}')]
    proc = subprocess.Popen(argv, env=env(domain), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            cwd=tmp)
    pids: dict[str, int] = {}
    cpu: dict[str, float] = {}
    lines: list[str] = []

    def read() -> None:
        for line in proc.stdout:
            lines.append(line)
            if m := STARTED.search(line):
                pids[m.group(1)] = int(m.group(2))
    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    while proc.poll() is None:
        for name, pid in list(pids.items()):
            if (c := cpu_seconds(pid)) is not None:
                cpu[name] = c
        time.sleep(0.1)
    reader.join(timeout=5)
    if proc.returncode != 0:
        raise SystemExit(f'launch failed ({proc.returncode}):\n{"".join(lines)[-3000:]}')
    with np.load(result) as data:
        return float(data['real_time_factor']), cpu


def bench_main(tmp: Path, rounds: int) -> None:
    rows, cpus = [], {False: [], True: []}
    for i in range(rounds):
        pair = {}
        for record in ((False, True) if i % 2 == 0 else (True, False)):
            pair[record], cpu = main_job(tmp, record, 50)
            cpus[record].append(cpu)
        rows.append((pair[False], pair[True]))
        print(f'main job round {i + 1}: real-time factor without --record {pair[False]:.3f}, with --record '
              f'{pair[True]:.3f}, ratio {pair[True] / pair[False]:.2f}', flush=True)
    without = statistics.median(r[0] for r in rows)
    with_ = statistics.median(r[1] for r in rows)
    ratio = statistics.median(r[1] / r[0] for r in rows)
    print(f'main job (lockstep step, {rounds} rounds side by side): median real-time factor without --record '
          f'{without:.3f}, with --record {with_:.3f}; ratio {ratio:.2f} (target >= 0.8)')
    names = sorted({n for c in cpus[True] + cpus[False] for n in c})
    print('  CPU s per process (median):  ' + '  '.join(f'{n}' for n in names))
    for record in (False, True):
        med = [statistics.median(c.get(n, 0.0) for c in cpus[record]) for n in names]
        print(f'  {"with" if record else "without"} --record:' + ''.join(f'  {n}={v:.1f}' for n, v in
                                                                        zip(names, med, strict=True)))


def bench_startup(tmp: Path, n: int) -> None:
    samples = []
    for i in range(n):
        t0 = time.monotonic()
        rec = subprocess.Popen([sys.executable, '-m', 'msbs_ros.launch.record_process', str(tmp / f'start_{i}')],
                               env=env(51), stderr=subprocess.PIPE, text=True)
        for line in rec.stderr:
            if 'Recording to' in line:
                samples.append(time.monotonic() - t0)
                break
        rec.send_signal(signal.SIGINT)
        rec.communicate(timeout=30)
    print(f'recorder start-up (process start to "Recording to", idle graph): median {statistics.median(samples):.2f} s'
          f', min {min(samples):.2f}, max {max(samples):.2f} ({n} starts; target <= 1.5 s)')


def bench_kill(tmp: Path) -> None:
    from mcap.reader import make_reader
    from msbs_ros.bag.reindex import reindex

    bag = tmp / 'killed'
    rec = subprocess.Popen([sys.executable, '-m', 'msbs_ros.cli', 'bag', 'record', '-e', '^/t/', '-o',
                            str(bag)], env=env(52), stderr=subprocess.DEVNULL)
    talk = subprocess.Popen([sys.executable, str(TALKER), '--count', '6000', '--rate', '1000', '--late-subs', '0',
                             '--late-count', '0'], env=env(52), stdout=subprocess.PIPE, text=True)
    ready = talk.stdout.readline()
    assert ready.startswith('READY'), ready
    time.sleep(3.0)
    rec.kill()
    killed = time.time_ns()
    rec.wait()
    talk.communicate(timeout=60)
    reindex(bag)
    with next(bag.glob('*.mcap')).open('rb') as fh:
        last = max(m.publish_time for _, _, m in make_reader(fh).iter_messages())
    print(f'SIGKILL while recording 1 kHz: the last message kept was published {(killed - last) / 1e9:.3f} s before '
          f'the kill (flush every 0.5 s)')


def bench_reindex(tmp: Path, big_mb: int) -> None:
    for label, mb in (('10 MB', 10), (f'{big_mb} MB', big_mb)):
        bag = tmp / f'rss_{mb}'
        code = f'''
import random
from pathlib import Path
from msbs_ros.bag.storage import BagWriter
from rosbags.typesys import Stores, get_typestore
ts = get_typestore(Stores.ROS2_JAZZY)
t = 'std_msgs/msg/String'
rng = random.Random(0)
datas = [ts.serialize_cdr(ts.types[t](data=''.join(rng.choice('abcdefghij') for _ in range(1000))), t)
         for _ in range(64)]
n = {mb} * 1_000_000 // (len(datas[0]) + 31)
with BagWriter(Path({str(bag)!r}), 'mcap') as w:
    h = w.add_topic('/s', t, ts.generate_msgdef(t, ros_version=2)[0], ts.hash_rihs01(t))
    for i in range(n):
        w.write(h, i * 1000, datas[i % 64])
        if i % 500 == 0:
            w.flush()
'''
        subprocess.run([sys.executable, '-c', code], check=True)
        (bag / 'metadata.yaml').unlink()
        mcap = next(bag.glob('*.mcap'))
        size = mcap.stat().st_size
        with mcap.open('r+b') as fh:
            fh.truncate(size - size // 10)  # no summary, a chunk cut in half: what a kill leaves
        probe = ('import resource, sys, time; from pathlib import Path; from msbs_ros.bag.reindex import reindex; '
                 f't0 = time.perf_counter(); r = reindex(Path({str(bag)!r})); dt = time.perf_counter() - t0; '
                 'print(r.messages, dt, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)')
        out = subprocess.run([sys.executable, '-c', probe], check=True, capture_output=True, text=True).stdout.split()
        print(f'reindex of a {label} bag ({size / 1e6:.0f} MB on disk, uncompressed, no summary, the last chunk '
              f'cut): {int(out[0]):,} messages in {float(out[1]):.1f} s, peak RSS {int(out[2]) / 1024:.0f} MB',
              flush=True)


def writer_throughput(tmp: Path, storage: str, compression: str = 'none', n: int = 100_000) -> None:
    from geometry_msgs.msg import PoseStamped
    from msbs_ros.bag.storage import BagWriter
    from rclpy.serialization import serialize_message
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    t = 'geometry_msgs/msg/PoseStamped'
    data = serialize_message(PoseStamped())
    t0 = time.perf_counter()
    with BagWriter(tmp / f'w_{storage}_{compression}', storage, compression=compression) as w:
        h = w.add_topic('/p', t, ts.generate_msgdef(t, ros_version=2)[0], ts.hash_rihs01(t))
        for i in range(n):
            w.write(h, i * 1000, data)
            if i % 5000 == 0:
                w.flush()
    dt = time.perf_counter() - t0
    print(f'BagWriter {storage:7s} {compression:4s}: {n / dt:,.0f} msgs/s ({n} PoseStamped, flush every 5000)')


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
                if i % 500 == 0:
                    w.flush()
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
        print(f'bag info {name}: {n} messages, {size / 1e6:.1f} MB: in-process median (with the CRC check of every '
              f'chunk) {statistics.median(samples) * 1e3:.1f} ms, CLI {cli * 1e3:.0f} ms')


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument('--rounds', type=int, default=3, help='main-job rounds (one run without and one with --record)')
    ap.add_argument('--startups', type=int, default=5)
    ap.add_argument('--big-mb', type=int, default=1000, help='size of the large reindex bag, MB')
    ap.add_argument('--count', type=int, default=5000, help='talker steps for the recorder throughput')
    ap.add_argument('--rate', type=float, default=5000.0, help='talker steps per second (upper bound)')
    ap.add_argument('--only', default='main,startup,kill,reindex,writer,recorder')
    a = ap.parse_args()
    only = set(a.only.split(','))
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        if 'main' in only:
            bench_main(tmp, a.rounds)
        if 'startup' in only:
            bench_startup(tmp, a.startups)
        if 'kill' in only:
            bench_kill(tmp)
        if 'reindex' in only:
            bench_reindex(tmp, a.big_mb)
        if 'writer' in only:
            for storage, compression in (('mcap', 'none'), ('mcap', 'zstd'), ('mcap', 'lz4'), ('sqlite3', 'none')):
                writer_throughput(tmp, storage, compression)
        if 'recorder' in only:
            for domain, storage in ((52, 'mcap'), (53, 'sqlite3')):
                recorder_throughput(tmp, storage, domain, a.count, a.rate)
            info_time(tmp)


if __name__ == '__main__':
    main()
