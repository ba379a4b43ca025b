"""ROS domain ids for tests: each run of a graph gets an id no other test (of this suite or of another suite
running at the same time on this machine) holds, leased through an exclusive file lock.

The locks live in ``$MSBS_TEST_LOCK_DIR`` (default ``/tmp/msbs-test-domains``); a lock ends with the process
that holds it, so a killed test run never leaks an id.  Ids 1..101 are leased: 0 is everybody's default, and from
102 on Fast DDS's ports (7400 + 250 * id + ...) fall into Linux's ephemeral port range, where another socket may
hold them ("choose a domain ID between 0 and 101", https://docs.ros.org/en/jazzy/Concepts/Intermediate/About-Domain-ID.html).

An id that a live process still uses (``ROS_DOMAIN_ID`` in its environment: an orphan of an earlier test) is not
leased, and :meth:`DomainLease.release` ends what is left on the lease's ids after a grace period, so one test's
straggler never joins the next test's graph.
"""
from __future__ import annotations

import fcntl
import os
import random
import signal
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

FIRST, LAST = 1, 101
#: s a process on a released id gets to end by itself (a launcher stopping its nodes) before it is killed
GRACE = 10.0


def users(domain_ids) -> dict[int, int]:
    """{pid: domain id} of the live processes (other than this one) whose environment sets one of the ids."""
    wanted = {f'ROS_DOMAIN_ID={d}'.encode(): d for d in domain_ids}
    found = {}
    for entry in os.listdir('/proc'):
        if not entry.isdigit() or int(entry) == os.getpid():
            continue
        try:
            with open(f'/proc/{entry}/environ', 'rb') as f:
                env = f.read().split(b'\0')
            with open(f'/proc/{entry}/stat', 'rb') as f:
                if f.read().rsplit(b')', 1)[-1].split()[0] == b'Z':
                    continue  # a zombie uses nothing
        except OSError:
            continue
        for var in env:
            if var in wanted:
                found[int(entry)] = wanted[var]
    return found


def _lock_dir() -> Path:
    d = Path(os.environ.get('MSBS_TEST_LOCK_DIR', '/tmp/msbs-test-domains'))
    d.mkdir(parents=True, exist_ok=True)
    return d


class DomainLease:
    """``n`` domain ids held until :meth:`release` (or the end of the process)."""

    def __init__(self, n: int = 1) -> None:
        self._files: list = []
        self.ids: list[int] = []
        candidates = list(range(FIRST, LAST + 1))
        random.shuffle(candidates)  # two suites starting together do not race for the same ids
        busy = set(users(candidates).values())
        for d in candidates:
            if d in busy:
                continue
            if len(self.ids) == n:
                break
            f = open(_lock_dir() / f'{d}.lock', 'w')  # noqa: SIM115 - held open for the lease
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                f.close()
                continue
            self._files.append(f)
            self.ids.append(d)
        if len(self.ids) < n:
            self.release()
            msg = f'no {n} free ROS domain ids in {FIRST}..{LAST} (locks in {_lock_dir()})'
            raise RuntimeError(msg)

    @property
    def id(self) -> int:
        return self.ids[0]

    def release(self) -> None:
        """End what still runs on the ids (after :data:`GRACE`; named on stderr), then give the ids back."""
        if self.ids:
            deadline = time.monotonic() + GRACE
            while (left := users(self.ids)) and time.monotonic() < deadline:
                time.sleep(0.1)
            for pid, d in left.items():
                print(f'msbs_testing.domains: process {pid} still on ROS domain {d} {GRACE:g} s after its test: '
                      'killed', file=sys.stderr)
                for sig in (signal.SIGCONT, signal.SIGKILL):
                    try:
                        os.kill(pid, sig)
                    except OSError:
                        pass
        for f in self._files:
            f.close()
        self._files.clear()
        self.ids = []


@contextmanager
def lease(n: int = 1) -> Iterator[list[int]]:
    """``with lease(2) as (a, b): ...``: two domain ids held for the block."""
    held = DomainLease(n)
    try:
        yield held.ids
    finally:
        held.release()
