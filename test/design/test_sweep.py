"""`msbs design sweep`: pool == serial bit for bit, a real Dask cluster (scheduler + two workers on 127.0.0.1)
gives the same table, a worker killed mid-sweep loses no row, failed designs are rows, Latin hypercube and
Monte Carlo tolerances."""
from __future__ import annotations

import csv
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from msbs_core.design import sweep as sw
from msbs_core.design.report import Design
from msbs_core.errors import InputError

BIN = Path(sys.executable).parent
MSBS = str(BIN / 'msbs')
DEADLINE = 240.0


@pytest.fixture(scope='module')
def short_config(tmp_path_factory) -> Path:
    """A run configuration with a short step experiment (each design a fraction of a second)."""
    p = tmp_path_factory.mktemp('cfg') / 'short.yaml'
    p.write_text('experiments:\n  step: {settle: 0.2, hold: 0.15}\n')
    return p


def _tasks(cfg: Path, metrics=('authority', 'capacity.fx', 'step_rmse', 'power_at_1N_drag_W')) -> list[sw.Task]:
    varies = [sw.parse_vary('rig.electromagnets.coils[0:4].radial_offset=0:0.01:2'),
              sw.parse_vary('control.bandwidth_hz=8:30:2')]
    return [sw.Task(n, Design(config_file=str(cfg)), p, {}, tuple(metrics)) for n, p in enumerate(sw.factorial(varies))]


@pytest.mark.slow
def test_pool_equals_serial_bit_for_bit(short_config):
    tasks = _tasks(short_config)
    serial = sw.run_sweep(tasks, workers=0)
    pool = sw.run_sweep(tasks, workers=2)
    assert [r['index'] for r in pool] == list(range(len(tasks)))
    assert pool == serial
    assert [r['status'] for r in serial] == ['ok', 'failed', 'ok', 'failed']  # 30 Hz: the design is refused
    assert 'controller design refused' in serial[1]['reason'] and serial[1]['metrics'] == {}
    # moving the upper coils out costs authority: the design list is really varied
    assert serial[2]['metrics']['authority.fz'] < serial[0]['metrics']['authority.fz']


def test_chunks_cover_every_task_once_a_few_per_worker():
    for n, workers in ((1, 2), (7, 2), (100, 2), (1000, 3), (5, 0)):
        parts = sw.chunks(n, workers)
        assert [i for part in parts for i in part] == list(range(n))
        assert max(len(p) for p in parts) <= 16
        if n >= 16 * max(1, workers):
            assert len(parts) >= 4 * max(1, workers)  # no worker left idle by one big last chunk
    assert sw.warm_up() == 'kernel'


def test_factorial_order_and_latin_hypercube():
    a, b = sw.parse_vary('a=0:1:2'), sw.parse_vary('b=10:30:3')
    assert sw.factorial([a, b]) == [{'a': 0.0, 'b': 10.0}, {'a': 0.0, 'b': 20.0}, {'a': 0.0, 'b': 30.0},
                                    {'a': 1.0, 'b': 10.0}, {'a': 1.0, 'b': 20.0}, {'a': 1.0, 'b': 30.0}]
    pts = sw.latin_hypercube([a, b], 10, seed=4)
    for key, lo, hi in (('a', 0, 1), ('b', 10, 30)):
        v = np.array([p[key] for p in pts])
        # one point in each tenth of the range
        assert sorted(np.floor((v - lo) / (hi - lo) * 10).astype(int).tolist()) == list(range(10))
    assert pts == sw.latin_hypercube([a, b], 10, seed=4)


@pytest.mark.parametrize('text', ['x=1:2', 'x=1:2:0', '=1:2:3', 'x=a:2:3', 'x=1:inf:3'])
def test_bad_vary_is_named(text):
    with pytest.raises(InputError, match='--vary'):
        sw.parse_vary(text)


def test_a_key_that_does_not_exist_is_a_failed_row(short_config):
    rows = sw.run_sweep([sw.Task(0, Design(config_file=str(short_config)), {'rig.electromagnets.coils[0].spin': 1.0},
                                 {}, ('authority',))], workers=0)
    assert rows[0]['status'] == 'failed' and "no 'spin'" in rows[0]['reason']


def test_tolerances_draw_per_item_and_report_a_spread(short_config):
    base = Design(config_file=str(short_config))
    tasks = sw.tolerance_tasks(base, [('rig.electromagnets.coils[*].center[2]', 5e-4),
                                      ('rig.permanent_magnets[*].remanence', 0.01)], 4, 7, ('step_rmse',
                                                                                         'operating_point.z'), {})
    assert len(tasks[0].add) == 10 and len(set(tasks[0].add.values())) == 10  # 8 coils + 2 magnets, own draws
    rows = sw.run_sweep(tasks, workers=0)
    header, body = sw.table(rows, sorted(tasks[0].add))
    assert all(r[-2] == 'ok' for r in body), body
    spread = sw.spread(header, body, sorted(tasks[0].add))
    assert 'rig.electromagnets.coils[0].center[2]' not in spread
    assert spread['operating_point.z']['std'] > 0 and spread['step_rmse.x']['n'] == 4


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _wait_for(path: Path, text: str, proc: subprocess.Popen) -> None:
    end = time.monotonic() + DEADLINE
    while time.monotonic() < end:
        if text in path.read_text(errors='replace'):
            return
        if proc.poll() is not None:
            raise AssertionError(f'{proc.args[:3]} exited: {path.read_text()[-2000:]}')
        time.sleep(0.1)
    raise AssertionError(f'no {text!r} in {path} within {DEADLINE} s: {path.read_text()[-2000:]}')


@pytest.fixture
def cluster(tmp_path):
    """A dask scheduler and two workers (no nanny, one thread each) on 127.0.0.1; stopped by PID."""
    port = _free_port()
    procs = []
    env = {**os.environ, 'DASK_DISTRIBUTED__WORKER__DAEMON': 'False'}
    try:
        log = tmp_path / 'scheduler.log'
        procs.append(subprocess.Popen([str(BIN / 'dask'), 'scheduler', '--host', '127.0.0.1', '--port', str(port),
                                       '--no-dashboard'], stdout=log.open('w'), stderr=subprocess.STDOUT, env=env))
        _wait_for(log, 'Scheduler at', procs[0])
        workers = []
        for n in range(2):
            wlog = tmp_path / f'worker{n}.log'
            w = subprocess.Popen([str(BIN / 'dask'), 'worker', f'tcp://127.0.0.1:{port}', '--nthreads', '1',
                                  '--no-nanny', '--no-dashboard', '--host', '127.0.0.1', '--name', f'w{n}'],
                                 stdout=wlog.open('w'), stderr=subprocess.STDOUT, env=env)
            procs.append(w)
            workers.append(w)
        for n, w in enumerate(workers):
            _wait_for(tmp_path / f'worker{n}.log', 'Registered to', w)
        yield f'tcp://127.0.0.1:{port}', workers, log
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=30)


SWEEP = ['design', 'sweep', '--vary', 'rig.electromagnets.coils[0:4].radial_offset=0:0.01:3', '--vary',
         'control.bandwidth_hz=9:11:2', '--metric', 'step_rmse', '--metric', 'authority.fz']


def _read(path: Path) -> list[list[str]]:
    with path.open() as f:
        return list(csv.reader(f))


@pytest.mark.slow
def test_dask_cluster_gives_the_serial_table_and_survives_a_killed_worker(cluster, tmp_path, short_config):
    address, workers, scheduler_log = cluster
    base = [MSBS, *SWEEP, '--run-config', str(short_config)]
    serial = subprocess.run([*base, '--workers', '0', '-o', str(tmp_path / 'serial.csv')], capture_output=True,
                            text=True, timeout=DEADLINE)
    assert serial.returncode == 0, serial.stderr
    ok = subprocess.run([*base, '--scheduler', address, '-o', str(tmp_path / 'dask.csv')], capture_output=True,
                        text=True, timeout=DEADLINE)
    assert ok.returncode == 0, ok.stderr
    assert _read(tmp_path / 'dask.csv') == _read(tmp_path / 'serial.csv')
    assert len(_read(tmp_path / 'serial.csv')) == 7 and all(r[-2] == 'ok' for r in _read(tmp_path / 'serial.csv')[1:])
    # again, with a worker SIGKILLed once the first design is done: its tasks go to the other worker
    run = subprocess.Popen([*base, '--scheduler', address, '-o', str(tmp_path / 'killed.csv')],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = run.stderr.readline()
        assert 'sweep: 1/6 designs' in line, line
        workers[0].kill()
        workers[0].wait(timeout=30)
        _, err = run.communicate(timeout=DEADLINE)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait(timeout=30)
    assert run.returncode == 0, err
    assert 'Remove worker' in scheduler_log.read_text()  # the scheduler saw the worker go
    assert _read(tmp_path / 'killed.csv') == _read(tmp_path / 'serial.csv')
