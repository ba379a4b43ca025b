"""Benchmark of the rig and its controller on two hosts (not a test: prints the figures, asserts nothing).

    sudo .venv/bin/python test/bench/bench_twohosts.py [--duration S] [--runs N]

Two "hosts" are two network namespaces joined by a veth pair (root only; data over UDP, as between two machines:
``msbs_testing.netns``).  Prints, in one run and side by side with the load average: the lockstep step
experiment's real-time factor on one host (whole launch) and across the link (``--only rig`` / ``--only
controller,experiment_driver`` with static peers), whether the two trajectories are equal bit for bit; then the
realtime step experiment on one host and across the link: deadline-met fraction and the plant's currents
lateness (arrival - deadline; negative: in time) p50 / p99 / max.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # a script, not a test: msbs_testing beside it
from msbs_testing.netns import LINK_ENV, two_hosts, why_not  # noqa: E402

SEED = '3'


def _launch(args, tmp: Path, name: str, domain_id: int, prefix=(), env=None) -> subprocess.Popen:
    cmd = [*prefix, sys.executable, '-m', 'msbs_ros.cli', 'launch', '--domain-id', str(domain_id), '--seed', SEED,
           *args]
    out = open(tmp / f'{name}.log', 'w')  # noqa: SIM115 - closed with the process
    return subprocess.Popen(cmd, env={**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', **(env or {})},
                            stdout=out, stderr=subprocess.STDOUT, cwd=tmp)


def _finish(procs, tmp: Path, names) -> None:
    for p, name in zip(procs, names, strict=True):
        try:
            code = p.wait(timeout=600)
        except subprocess.TimeoutExpired:
            p.kill()
            code = 'timeout'
        if code not in (0, 4):  # 4: model lost, a figure too (its result file is written)
            raise SystemExit(f'{name} failed ({code}):\n{(tmp / f"{name}.log").read_text()[-3000:]}')


def one_host(mode: str, duration: float, domain_id: int) -> dict:
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        p = _launch(['--mode', mode, '--experiment', 'step', '--duration', str(duration), '--result', 'r.npz'],
                    tmp, 'one', domain_id)
        _finish([p], tmp, ['one'])
        return dict(np.load(tmp / 'r.npz', allow_pickle=False))


def across(mode: str, duration: float, domain_id: int, rig_host, ctl_host) -> dict:
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        os.chmod(tmp, 0o755)
        common = ['--mode', mode, '--experiment', 'step', '--duration', str(duration)]
        rig = _launch([*common, '--only', 'rig', '--peer', ctl_host.address], tmp, 'rig', domain_id,
                      rig_host.argv(), LINK_ENV)
        ctl = _launch([*common, '--only', 'controller,experiment_driver', '--peer', rig_host.address, '--result',
                       'r.npz'], tmp, 'ctl', domain_id, ctl_host.argv(), LINK_ENV)
        _finish([ctl, rig], tmp, ['ctl', 'rig'])
        return dict(np.load(tmp / 'r.npz', allow_pickle=False))


def plant(result) -> dict[str, str]:
    return json.loads(str(result['diagnostics']))['plant: health']


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--duration', type=float, default=3.0, help='s of the step experiment (default 3)')
    ap.add_argument('--runs', type=int, default=1, help='runs of each realtime case (default 1)')
    a = ap.parse_args()
    reason = why_not()
    if reason:
        raise SystemExit(f'bench_twohosts: {reason}')
    domain = 200 + os.getpid() % 30
    with two_hosts('b') as (rig_host, ctl_host):
        print(f'load average {os.getloadavg()[0]:.1f}; link {rig_host.address} <-> {ctl_host.address} (veth, UDPv4)')
        t0 = time.monotonic()
        lock_one = one_host('lockstep', a.duration, domain)
        lock_link = across('lockstep', a.duration, domain + 1, rig_host, ctl_host)
        same = np.array_equal(lock_one['pose'], lock_link['pose'])
        print(f'lockstep step {a.duration:g} s   real-time factor: one host {float(lock_one["real_time_factor"]):.3f}, '
              f'two hosts {float(lock_link["real_time_factor"]):.3f}; trajectories equal bit for bit: {same}')
        print('realtime step (plant /diagnostics)       deadline-met   lateness p50 / p99 / max [ms]   first miss [s]')
        for run in range(a.runs):
            for label, result in (('one host', one_host('realtime', a.duration, domain + 2)),
                                  ('two hosts', across('realtime', a.duration, domain + 3, rig_host, ctl_host))):
                h = plant(result)
                lost = f'   model lost: {result["touchdown"]}' if str(result.get('touchdown', '')) else ''
                print(f'  {label:<10} run {run + 1}                       {h.get("deadline-met fraction", "?"):>10}   '
                      f'{h.get("currents lateness p50 [ms]", "?"):>7} / {h.get("currents lateness p99 [ms]", "?"):>7}'
                      f' / {h.get("currents lateness max [ms]", "?"):>7}   {h.get("first deadline miss at t [s]")}'
                      f'{lost}')
        print(f'({time.monotonic() - t0:.0f} s; load average now {os.getloadavg()[0]:.1f})')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
