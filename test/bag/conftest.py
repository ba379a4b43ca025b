"""Shared fixtures of the bag tests: one recording session (four recorders, one talker) reused by every test.

Recorders A (mcap, --regex, SIGINT), B (sqlite3, --all minus rosout/parameter_events, SIGTERM), C (mcap,
--topics, SIGKILL mid-stream) and D (sqlite3, --regex, SIGKILL mid-stream) listen to one talker that waits
until all four have matched, publishes 3 topics at 200 Hz for 3 s, then a late topic (dynamic discovery).
The session's graph runs on a domain id leased for it (msbs_testing.domains).
"""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from msbs_testing.bagtools import TALKER, msbs, stop
from msbs_testing.domains import DomainLease
from msbs_testing.graph import ros_env

COUNT, RATE, KILL_AFTER = 600, 200.0, 1.8  # messages per topic, Hz, s after READY


@dataclass
class Session:
    root: Path
    bags: dict[str, Path]
    storage: dict[str, str]
    returncodes: dict[str, int]
    stderr: dict[str, str]
    sent: dict[str, int]
    publish_times: list[float]  #: wall time of each main-phase step (seq)
    kill_time: float


@pytest.fixture(scope='session')
def session(tmp_path_factory: pytest.TempPathFactory) -> Session:
    root = tmp_path_factory.mktemp('bags')
    lease = DomainLease(1)
    domain = lease.id
    specs = {
        'A': ('-s', 'mcap', '-e', '^/t/'),
        'B': ('-s', 'sqlite3', '--all', '-x', '^/(rosout|parameter_events)$'),
        'C': ('-s', 'mcap', '--topics', '/t/pose', '/t/joint', '/t/str', '/t/late'),
        'D': ('-s', 'sqlite3', '-e', '^/t/'),
    }
    procs: dict[str, subprocess.Popen] = {}
    talker = None
    try:
        for name, spec in specs.items():
            procs[name] = msbs('bag', 'record', *spec, '-o', f'bags/run_{name}', '--node-name', f'rec_{name}',
                               cwd=root, domain=domain)
        talker = subprocess.Popen([sys.executable, str(TALKER), '--subs', '4', '--late-subs', '2', '--count',
                                   str(COUNT), '--rate', str(RATE)], cwd=root, env=ros_env(domain),
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        ready = talker.stdout.readline()
        assert ready.startswith('READY'), f'talker did not start: {ready!r} {talker.stderr.read()}'
        time.sleep(KILL_AFTER)
        kill_time = time.time()
        for name in ('C', 'D'):
            procs[name].kill()
        out, err = talker.communicate(timeout=60)
        assert talker.returncode == 0, err
        result = json.loads(out.strip().splitlines()[-1])
        codes, errs = {}, {}
        codes['A'], errs['A'] = stop(procs['A'], signal.SIGINT)
        codes['B'], errs['B'] = stop(procs['B'], signal.SIGTERM)
        for name in ('C', 'D'):
            codes[name], errs[name] = stop(procs[name], signal.SIGKILL)
    finally:
        for p in [*procs.values(), *([talker] if talker else [])]:
            if p.poll() is None:
                p.kill()
                p.wait()
        lease.release()
    return Session(root, {n: root / 'bags' / f'run_{n}' for n in specs},
                   {n: s[1] for n, s in specs.items()}, codes, errs, result['sent'], result['times'], kill_time)
