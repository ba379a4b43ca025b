"""ROS domain ids for tests: each run of a graph gets an id no other test (of this suite or of another suite
running at the same time on this machine) holds, leased through an exclusive file lock.

The locks live in ``$MSBS_TEST_LOCK_DIR`` (default ``/tmp/msbs-test-domains``); a lock ends with the process
that holds it, so a killed test run never leaks an id.  Ids 1..232 are leased; 0 (everybody's default) is not.
"""
from __future__ import annotations

import fcntl
import os
import random
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

FIRST, LAST = 1, 232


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
        for d in candidates:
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
        for f in self._files:
            f.close()
        self._files.clear()


@contextmanager
def lease(n: int = 1) -> Iterator[list[int]]:
    """``with lease(2) as (a, b): ...``: two domain ids held for the block."""
    held = DomainLease(n)
    try:
        yield held.ids
    finally:
        held.release()
