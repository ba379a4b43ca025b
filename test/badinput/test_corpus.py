"""Item 7 of issue 10: every case of the generated bad-input corpus (msbs_testing.badinput) gives its documented
outcome: exit 2 with one line on stderr and no traceback, inputs unchanged, no node started (a few good inputs:
exit 0).  Cases run in this process (msbs_ros.cli.main); a few run as the real `msbs` command.  Per-case times are
figures of test/bench/bench_badinput.py; here a generous alarm only turns a hang into a failure.
"""
from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pytest
from msbs_testing.badinput import corpus, run_case

CASES = corpus()
HANG_GUARD = 60  #: s; a case still running then is a hang (the documented bound is 5 s, see the benchmark)


def test_corpus_is_large_and_covers_every_kind():
    kinds = {c.kind for c in CASES}
    assert len(CASES) >= 300 and kinds == {'rig', 'run_config', 'params', 'table', 'cli'}
    assert sum(c.expect in (0, 'started') for c in CASES) >= 5  # good inputs: success is told from refusal


def _alarm(signum, frame):
    raise TimeoutError(f'still running after {HANG_GUARD} s')


@pytest.mark.parametrize('case', CASES, ids=[c.name for c in CASES])
def test_bad_input_gives_one_line_and_exit_2(case, tmp_path):
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(HANG_GUARD)
    try:
        outcome = run_case(case, tmp_path / 'case')
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    problems = outcome.problems(case, budget=HANG_GUARD)
    assert not problems, f'{case.name}: {problems}'


SUBPROCESS = ('rig: alias bomb in notes', 'params: int where a float is declared (limit: 40)',
              'cli: launch --record into an existing folder', 'cli: sim --duration 1e9',
              'run config: control null')


@pytest.mark.parametrize('name', SUBPROCESS)
def test_as_the_real_command(name, tmp_path):
    case = next(c for c in CASES if c.name == name)
    for file, data in case.files.items():
        (tmp_path / file).write_bytes(data)
    argv = [a.replace('{d}', str(tmp_path)) for a in case.argv[1:]]
    before = {f: (tmp_path / f).stat().st_mtime_ns for f in case.files}
    run = subprocess.run([str(Path(sys.executable).parent / 'msbs'), *argv], capture_output=True, text=True,
                         timeout=HANG_GUARD, cwd=tmp_path)
    lines = run.stderr.strip().splitlines()
    assert run.returncode == 2 and len(lines) == 1 and 'Traceback' not in run.stderr, run.stderr
    assert lines[0].startswith(f'msbs {argv[0]}: error: ')
    assert {f: (tmp_path / f).stat().st_mtime_ns for f in case.files} == before
