"""Sweep throughput (designs per second): serial, a process pool of 2, and local Dask clusters of 1 and 2 workers, on
the same design list, in one run; checks the tables are equal.

    python test/bench/bench_design.py [--designs N] [--metric NAME ...] [--engine kernel|python]

Targets (issue "a compiled closed loop", 2-core machine, 100 designs of authority + capacity + step RMSE):
>= 5 designs/s on 2 cores; Dask 2 workers >= 1.8x Dask 1 worker.  Each executor's time includes its start-up
(spawning the pool and its workers' warm-up, the serial run's warm-up); the Dask clusters are started and their
workers warmed before their timing, as a running cluster's are.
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
        c.run(sw.warm_up)  # a running cluster's workers are warm: imports done, compiled loop loaded
    return f'tcp://127.0.0.1:{port}', procs


def _stop(procs: list[subprocess.Popen]) -> None:
    """Workers first, then the scheduler (a worker whose scheduler is gone may wait for it); kill what hangs."""
    for pr in reversed(procs):
        pr.send_signal(signal.SIGTERM)
        try:
            pr.wait(timeout=20)
        except subprocess.TimeoutExpired:
            pr.kill()
            pr.wait(timeout=20)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument('--designs', type=int, default=100)
    p.add_argument('--metric', action='append', default=None)
    p.add_argument('--engine', choices=('kernel', 'python'), default='kernel')
    a = p.parse_args()
    metrics = tuple(a.metric or ('authority', 'capacity', 'step_rmse'))
    vary = sw.parse_vary(f'rig.electromagnets.coils[0:4].radial_offset=0:0.01:{a.designs}')
    tasks = [sw.Task(n, Design(engine=a.engine), v, {}, metrics) for n, v in enumerate(sw.factorial([vary]))]
    results = {}
    t0 = time.perf_counter()
    sw.warm_up()  # the serial run's start-up (the compiled loop loaded), as the pool's workers pay theirs
    results['serial'] = (sw.run_sweep(tasks, workers=0), time.perf_counter() - t0)
    t0 = time.perf_counter()
    results['pool of 2'] = (sw.run_sweep(tasks, workers=2), time.perf_counter() - t0)
    for n in (1, 2):
        address, procs = _cluster(n)
        try:
            t0 = time.perf_counter()
            rows = sw.run_sweep(tasks, scheduler=address)
            results[f'dask, {n} worker{"s" if n > 1 else ""}'] = (rows, time.perf_counter() - t0)
        finally:
            _stop(procs)
    ref = results['serial'][0]
    failed = sum(r['status'] != 'ok' for r in ref)
    print(f'{len(tasks)} designs ({failed} failed), metrics {", ".join(metrics)}, engine {a.engine}')
    for name, (rows, wall) in results.items():
        print(f'{name:16} {wall:7.2f} s  {len(tasks) / wall:6.3f} designs/s  table == serial: {rows == ref}')
    one, two = results['dask, 1 worker'][1], results['dask, 2 workers'][1]
    print(f'dask 2 workers / 1 worker: {one / two:.2f}x')
    return 0


if __name__ == '__main__':
    sys.exit(main())
