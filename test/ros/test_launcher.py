"""The launcher without ROS processes: option checks, the process list it builds, the supervisor's behaviour."""
from __future__ import annotations

import os
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from msbs_core.errors import ConfigError
from msbs_ros.launch.graph import LaunchOptions, graph_env, graph_processes
from msbs_ros.launch.supervisor import ProcessSpec, Supervisor


def test_processes_carry_params_mode_and_isolation(tmp_path):
    user = tmp_path / 'p.yaml'
    user.write_text('controller:\n  ros__parameters:\n    bandwidth_hz: 8.0\n')
    opts = LaunchOptions(mode='lockstep', experiment='step', duration=2.0, params=user, domain_id=83, seed=4)
    specs, experiment = graph_processes(opts)
    names = [s.name for s in specs]
    assert names == ['plant', 'laser_sensor', 'controller', 'amplifier', 'scene', 'experiment_driver']
    assert experiment == 'step'
    ctrl = next(s for s in specs if s.name == 'controller').argv
    i = ctrl.index('--ros-args')
    assert ctrl[i + 1:i + 3] == ['-r', '__node:=controller']
    files = [ctrl[j + 1] for j, a in enumerate(ctrl) if a == '--params-file']
    assert files[-1] == str(user) and Path(files[0]).name == 'controller.yaml'  # the user's file wins
    assert "mode:='lockstep'" in ctrl and 'use_sim_time:=true' in ctrl and 'wait_for_driver:=true' in ctrl
    sensor = next(s for s in specs if s.name == 'laser_sensor').argv
    assert 'seed:=4' in sensor
    env = graph_env(opts)
    assert env['ROS_DOMAIN_ID'] == '83' and env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    specs, experiment = graph_processes(LaunchOptions(mode='realtime', domain_id=83))
    assert experiment is None and 'experiment_driver' not in [s.name for s in specs]


@pytest.mark.parametrize('opts,match', [
    (LaunchOptions(mode='fast'), 'mode'),
    (LaunchOptions(duration=-1.0), 'duration'),
    (LaunchOptions(domain_id=999), 'domain'),
    (LaunchOptions(params=Path('/nonexistent.yaml')), 'not found'),
])
def test_bad_options_refused_before_start(opts, match):
    with pytest.raises(ConfigError, match=match):
        graph_processes(opts)


def test_params_file_with_unknown_key_refused(tmp_path):
    f = tmp_path / 'bad.yaml'
    f.write_text('plant:\n  ros__parameters:\n    substep: 3\n')
    with pytest.raises(ConfigError, match='substep: not a parameter of plant'):
        graph_processes(LaunchOptions(params=f))


def _py(code: str) -> list[str]:
    return [sys.executable, '-c', code]


def test_supervisor_prefixes_lines_and_names_the_dead(capsys):
    specs = [ProcessSpec('sleeper', _py('import time; print("hello", flush=True); time.sleep(30)')),
             ProcessSpec('crasher', _py('import time, sys; time.sleep(0.5); sys.exit(3)'))]
    sup = Supervisor(specs, grace=2.0)
    outcome = sup.run()
    out = capsys.readouterr().out
    assert outcome.reason == 'died' and outcome.node == 'crasher' and outcome.node_code == 3 and outcome.code == 1
    assert '[sleeper] hello' in out and 'node crasher died (exit code 3)' in out
    assert outcome.codes['sleeper'] == -signal.SIGINT or outcome.codes['sleeper'] is not None


def test_supervisor_done_when_the_experiment_ends():
    specs = [ProcessSpec('node', _py('import time; time.sleep(30)')),
             ProcessSpec('experiment_driver', _py('print("done")'))]
    outcome = Supervisor(specs, grace=2.0).run(until='experiment_driver')
    assert outcome.reason == 'done' and outcome.code == 0
    assert outcome.codes['node'] is not None  # stopped, not left running


def test_realtime_chain_holds_the_cpu_latency_unless_told_not_to():
    chain = ('rig_nodes', 'controller')
    specs, _ = graph_processes(LaunchOptions(mode='realtime', domain_id=83))
    assert {s.name for s in specs} >= set(chain)
    assert not any('cpu_latency_hold:=false' in ' '.join(s.argv) for s in specs)  # the node default: held
    specs, _ = graph_processes(LaunchOptions(mode='realtime', domain_id=83, cpu_latency_hold=False))
    for s in specs:
        if s.name in chain:
            assert 'cpu_latency_hold:=false' in ' '.join(s.argv), s.name


def test_hold_cpu_latency_holds_zero_while_the_process_lives(tmp_path):
    from msbs_ros.process import CPU_LATENCY_DEVICE

    if not os.access(CPU_LATENCY_DEVICE, os.W_OK):
        pytest.skip(f'{CPU_LATENCY_DEVICE} is not writable here (needs root)')
    holder = subprocess.Popen(_py('from msbs_ros.process import hold_cpu_latency; import sys, time; '
                                  'print(hold_cpu_latency(), flush=True); time.sleep(60)'),
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == 'None'  # no problem reported
        with open(CPU_LATENCY_DEVICE, 'rb') as f:  # reads the effective request of every holder
            assert struct.unpack('i', f.read(4))[0] == 0
    finally:
        holder.kill()
        holder.wait()


def test_supervisor_stops_the_observers_after_the_others(tmp_path):
    """A node that takes 1 s to leave (handing over its last messages) ends before the recorder is signalled."""
    node = ('import signal, sys, time, pathlib\n'
            'def bye(*_):\n'
            '    time.sleep(1.0); pathlib.Path(sys.argv[1]).write_text(repr(time.time())); sys.exit(0)\n'
            'signal.signal(signal.SIGINT, bye)\n'
            'print("up", flush=True)\n'
            'while True: time.sleep(0.05)\n')
    rec = ('import signal, sys, time, pathlib\n'
           'def bye(*_):\n'
           '    pathlib.Path(sys.argv[1]).write_text(repr(time.time())); sys.exit(0)\n'
           'signal.signal(signal.SIGINT, bye)\n'
           'print("up", flush=True)\n'
           'while True: time.sleep(0.05)\n')
    left, signalled = tmp_path / 'node_left', tmp_path / 'recorder_signalled'
    sup = Supervisor([ProcessSpec('recorder', [*_py(rec), str(signalled)], observer=True),
                      ProcessSpec('node', [*_py(node), str(left)])], grace=10.0)
    sup.start()
    deadline = time.monotonic() + 60
    while sum('up' in ''.join(t) for t in sup.tails.values()) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    codes = sup.stop()
    assert codes == {'recorder': 0, 'node': 0}
    assert float(signalled.read_text()) >= float(left.read_text())


def test_an_orphan_leaves_without_waiting_for_its_subscribers(monkeypatch):
    from msbs_ros.nodes import spin

    from msbs_ros import process

    class Pub:
        def __init__(self):
            self.calls = 0

        def wait_for_all_acked(self, _timeout):
            self.calls += 1
            return False  # a dead subscriber never acknowledges

    class Node:
        def __init__(self):
            self.publishers = [Pub(), Pub()]

    looks = []

    def gone_after_three() -> bool:
        looks.append(1)
        return len(looks) > 3

    nodes = [Node()]
    spin.flush_publishers(nodes, 3600.0, abandon=gone_after_three)
    assert [p.calls for p in nodes[0].publishers] == [3, 0]  # left at the first look after the launcher died
    # the default abandons when the launcher is no longer the parent (MSBS_LAUNCHER_PID names another process)
    monkeypatch.setenv(process.ENV, str(os.getppid() + 1 if os.getppid() != 1 else 2))
    nodes = [Node()]
    spin.flush_publishers(nodes, 3600.0)
    assert [p.calls for p in nodes[0].publishers] == [0, 0]


def test_cpu_per_period_from_the_kernels_accounting():
    from msbs_ros.launch import cpu

    spent = cpu.cpu_seconds(os.getpid())
    assert spent is not None and spent > 0
    assert cpu.cpu_seconds(2**22 + 12345) is None  # no such process

    class Proc:
        def __init__(self, pid):
            self.pid, self.returncode = pid, None

    account = cpu.CpuAccount()
    assert account.per_period(1000) == {} and 'no first period' in account.report(1000)
    procs = {'me': Proc(os.getpid())}
    account.mark_start(procs)
    before = account.at_start['me']
    end = time.process_time() + 0.2
    while time.process_time() < end:  # burn 0.2 s of CPU
        pass
    account.sample(procs)
    per = account.per_period(100)['me']
    assert per == pytest.approx((account.last['me'] - before) / 100) and per >= 0.0015  # clock ticks of 10 ms
    assert 'total' in account.report(100) and 'start-up to the first period' in account.report(100)


def test_quiet_turns_the_drivers_progress_lines_off():
    def driver_argv(**kw):
        specs, _ = graph_processes(LaunchOptions(mode='lockstep', experiment='step', domain_id=83, **kw))
        return ' '.join(next(s for s in specs if s.name == 'experiment_driver').argv)
    assert 'progress_period' not in driver_argv()  # the node's default (5 s)
    assert 'progress_period:=0.0' in driver_argv(quiet=True)


def test_the_recorder_and_the_peer_watch_run_at_the_chains_priority(tmp_path):
    """Below a SCHED_FIFO chain the recorder fell seconds behind and overflowed its socket (launch/graph.py)."""
    from msbs_ros.process import PRIORITY_ENV

    specs, _ = graph_processes(LaunchOptions(mode='realtime', domain_id=83, rig='nodes', record=tmp_path / 'bag',
                                             experiment='hold'))
    recorder = next(s for s in specs if s.name == 'recorder')
    assert recorder.env.get(PRIORITY_ENV) == '10' and 'realtime_priority:=10' in ' '.join(
        next(s for s in specs if s.name == 'plant').argv)
    specs, _ = graph_processes(LaunchOptions(mode='realtime', domain_id=83, only=frozenset({'controller'}),
                                             experiment='hold'))
    assert next(s for s in specs if s.name == 'peer_watch').env.get(PRIORITY_ENV) == '10'
    specs, _ = graph_processes(LaunchOptions(mode='realtime', domain_id=83, rig='nodes', record=tmp_path / 'b2',
                                             realtime_priority=0))
    assert PRIORITY_ENV not in next(s for s in specs if s.name == 'recorder').env


def test_a_launch_logs_its_progress_while_it_runs(tmp_path, domain_id):
    from msbs_testing.graph import Launch

    params = tmp_path / 'params.yaml'
    params.write_text('experiment_driver:\n  ros__parameters:\n    progress_period: 0.3\n')
    with Launch('--mode', 'lockstep', '--rtf', '1', '--rig', 'single', '--experiment', 'hold', '--duration', '2',
                '--no-scene',
                '--params', str(params), domain_id=domain_id, cwd=tmp_path) as launch:
        code, out = launch.wait(200)
    assert code == 0, out[-3000:]
    import re
    shown = [float(m.group(1)) for m in re.finditer(r'\[experiment_driver\].*progress: t = ([0-9.]+) s of 2 s', out)]
    assert shown and shown == sorted(shown) and all(0 <= t <= 2.0 for t in shown), out[-3000:]
