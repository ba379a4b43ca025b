"""Sweep throughput (designs per second): serial, a process pool of 2 and a local Dask cluster of 2 workers, on the
same design list, in one run; checks the three tables are equal.

    python test/bench/bench_design.py [--designs N] [--metric NAME ...]
"""
from __future__ import annotations

import argparse
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from msbs_core.design import sweep as sw
from msbs_core.design.report import Design

BIN = Path(sys.executable).parent


def _port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _cluster(n: int) -> tuple[str, list[subprocess.Popen]]:
    port = _port()
    procs = [subprocess.Popen([str(BIN / 'dask'), 'scheduler', '--host', '127.0.0.1', '--port', str(port),
                               '--no-dashboard'], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    for k in range(n):
        procs.append(subprocess.Popen([str(BIN / 'dask'), 'worker', f'tcp://127.0.0.1:{port}', '--nthreads', '1',
                                       '--no-nanny', '--no-dashboard', '--host', '127.0.0.1', '--name', f'w{k}'],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    from distributed import Client
    with Client(f'tcp://127.0.0.1:{port}', timeout='60s') as c:
        c.wait_for_workers(n, timeout=120)
    return f'tcp://127.0.0.1:{port}', procs


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument('--designs', type=int, default=8)
    p.add_argument('--metric', action='append', default=None)
    a = p.parse_args()
    metrics = tuple(a.metric or ('authority', 'capacity', 'step_rmse'))
    vary = sw.parse_vary(f'rig.electromagnets.coils[0:4].radial_offset=0:0.01:{a.designs}')
    tasks = [sw.Task(n, Design(), v, {}, metrics) for n, v in enumerate(sw.factorial([vary]))]
    address, procs = _cluster(2)
    results = {}
    try:
        for name, kw in (('serial', {'workers': 0}), ('pool of 2', {'workers': 2}), ('dask, 2 workers',
                                                                                    {'scheduler': address})):
            t0 = time.perf_counter()
            rows = sw.run_sweep(tasks, **kw)
            wall = time.perf_counter() - t0
            results[name] = (rows, wall)
    finally:
        for pr in procs:
            pr.send_signal(signal.SIGTERM)
        for pr in procs:
            pr.wait(timeout=60)
    ref = results['serial'][0]
    print(f'{len(tasks)} designs, metrics {", ".join(metrics)}')
    for name, (rows, wall) in results.items():
        print(f'{name:16} {wall:7.2f} s  {len(tasks) / wall:6.3f} designs/s  table == serial: {rows == ref}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
