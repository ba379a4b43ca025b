"""Benchmark (not a test): the bad-input figures of issue 10 and the 1 MB rig-file load time.

    PYTHONPATH=test .venv/bin/python test/bench/bench_badinput.py [--corpus] [--timeout S] [--json FILE]

Load time: a 1 MB rig file (the shipped rig with a 1 MB ``notes`` text) and 1 MB of YAML structure (the rig with
a large unknown list, refused after parsing), best of 5, through ``msbs_core.rig.rig_file.load_rig_spec``.
``--corpus``: every case of ``msbs_testing.badinput`` in a forked child (timeout, 3 GB address-space limit), counted
by outcome: documented (exit 2, one line, inputs unchanged; exit 0 for the good inputs), traceback, hang (no answer
within --timeout, default 10 s), killed, started (``msbs launch`` would have started nodes), exit 0 on a bad
input (silently accepted), other; plus the slowest case.  To measure an older checkout, put its sources first on
the path: ``PYTHONPATH=/tmp/old/src/msbs_core:/tmp/old/src/msbs_ros:test``.
"""
from __future__ import annotations

import argparse
import collections
import json
import tempfile
import time
from pathlib import Path

import yaml
from msbs_core.errors import ConfigError
from msbs_core.rig.rig_file import load_rig_spec
from msbs_testing.badinput import RIG, corpus, run_isolated, warm_up

import msbs_core


def _load_time(path: Path, repeat: int = 5) -> tuple[float, str]:
    best, result = float('inf'), ''
    for _ in range(repeat):
        t0 = time.perf_counter()
        try:
            load_rig_spec(path)
            result = 'accepted'
        except ConfigError as exc:
            result = f'refused: {str(exc)[len(str(path)) + 2:][:70]}'
        best = min(best, time.perf_counter() - t0)
    return best, result


def _fit(make, size: int = 990_000) -> str:
    """The YAML text of ``make(n)`` with the largest n whose text is at most ``size`` bytes (bisection)."""
    lo, hi = 1, 1
    while len(yaml.safe_dump(make(hi), sort_keys=False).encode()) <= size:
        lo, hi = hi, hi * 2
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if len(yaml.safe_dump(make(mid), sort_keys=False).encode()) <= size else (lo, mid)
    return yaml.safe_dump(make(lo), sort_keys=False)


def load_times(folder: Path) -> dict:
    def notes(n: int) -> dict:
        return {'rig': dict(RIG['rig'], notes='\n'.join(f'line {i}: ' + 'x' * 60 for i in range(n)))}

    def structure(n: int) -> dict:
        return {'rig': dict(RIG['rig'], extra=[{'name': f'c{i}', 'center': [0.1, 0.2, 0.3], 'axis': [0, 0, 1]}
                                               for i in range(n)])}
    out = {}
    for name, make in (('1 MB notes', notes), ('1 MB structure', structure)):
        path = folder / f'{name.replace(" ", "_")}.yaml'
        path.write_text(_fit(make))
        seconds, result = _load_time(path)
        out[name] = {'bytes': path.stat().st_size, 'seconds': seconds, 'result': result}
        print(f'{name:15s} {path.stat().st_size:>9d} bytes: {seconds * 1e3:8.1f} ms  ({result})')
    return out


def classify(case, outcome) -> str:
    if not outcome.problems(case, budget=float('inf')):
        return 'documented'
    if outcome.code in ('traceback', 'hang', 'killed', 'started'):
        return str(outcome.code)
    if outcome.code == 0 and case.expect != 0:
        return 'exit 0 on a bad input'
    lines = [line for line in outcome.stderr.splitlines() if line.strip()]
    if outcome.code == case.expect and len(lines) > 1:
        return 'right exit code, more than one line'
    return f'other (exit {outcome.code})'


def run_corpus(folder: Path, timeout: float) -> dict:
    cases = corpus()
    warm_up()
    counts: collections.Counter = collections.Counter()
    by_kind: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    examples: dict[str, list[str]] = collections.defaultdict(list)
    slowest = (0.0, '')
    t0 = time.perf_counter()
    for i, case in enumerate(cases):
        outcome = run_isolated(case, folder / f'case{i}', timeout=timeout)
        label = classify(case, outcome)
        counts[label] += 1
        by_kind[case.kind][label] += 1
        examples[label].append(case.name)
        if outcome.seconds == outcome.seconds and outcome.seconds > slowest[0]:
            slowest = (outcome.seconds, case.name)
    total = time.perf_counter() - t0
    print(f'\n{len(cases)} cases in {total:.0f} s ({msbs_core.__file__})')
    for label, n in counts.most_common():
        print(f'  {label:38s} {n:4d}   e.g. {"; ".join(examples[label][:4])[:150]}')
    print('  by kind: ' + '; '.join(f'{k}: {dict(v)}' for k, v in by_kind.items()))
    print(f'  slowest case: {slowest[0]:.2f} s ({slowest[1]})')
    return {'cases': len(cases), 'counts': dict(counts), 'by_kind': {k: dict(v) for k, v in by_kind.items()},
            'examples': {k: v for k, v in examples.items() if k != 'documented'}, 'slowest': slowest}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--corpus', action='store_true', help='also run the bad-input corpus (minutes)')
    parser.add_argument('--timeout', type=float, default=10.0, help='seconds before a case counts as a hang')
    parser.add_argument('--json', help='write the figures here')
    args = parser.parse_args()
    print(f'msbs_core from {msbs_core.__file__}; libyaml C parser: {yaml.__with_libyaml__}')
    with tempfile.TemporaryDirectory() as tmp:
        figures = {'load': load_times(Path(tmp))}
        if args.corpus:
            figures['corpus'] = run_corpus(Path(tmp), args.timeout)
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=1))


if __name__ == '__main__':
    main()
