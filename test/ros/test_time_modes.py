"""The time the rig keeps: realtime equals lockstep up to its first deadline miss, paced lockstep, stall
detection, no orphans, a lost model is exit 4, one graph per domain, strays are not believed."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from msbs_core.sim.report import load_result
from msbs_testing.graph import Launch, alive, first_departure, ros_env, wait_until

pytestmark = pytest.mark.timeout(240)
SEED = '3'


def _run(tmp_path, name, *args, domain_id, timeout=180):
    result = tmp_path / f'{name}.npz'
    launch = Launch(*args, '--seed', SEED, '--result', str(result), domain_id=domain_id, cwd=tmp_path / name)
    try:
        code, out = launch.wait(timeout)
    finally:
        launch.close()
    return code, out, (load_result(result) if result.is_file() else None)


def _first_difference(a, b) -> float | None:
    """t (s) of the first period where the poses of results a and b differ (compared on the periods both hold)."""
    ka, kb = np.rint(a['t'] * 1e3).astype(int), np.rint(b['t'] * 1e3).astype(int)
    common, ia, ib = np.intersect1d(ka, kb, return_indices=True)
    # the comparison must not be vacuous; a realtime driver starved on a loaded machine may lose some poses
    assert len(common) > 0.5 * max(len(ka), len(kb)), f'the driver lost most periods ({len(common)} in common)'
    diff = np.nonzero(np.any(a['pose'][ia] != b['pose'][ib], axis=1))[0]
    return float(common[diff[0]] * 1e-3) if len(diff) else None


def _first_miss(result) -> float | None:
    return first_departure(result)


def _compare_with_lockstep(lock, rt, dt=1e-3):
    """The realtime run equals the lockstep run bit for bit up to its first deadline miss (all of it if none);
    returns (first miss t or None, first differing t or None)."""
    first_miss = _first_miss(rt)
    parted = _first_difference(lock, rt)
    if first_miss is None:
        assert parted is None, f'no deadline missed, yet the trajectories part at t = {parted:.3f} s'
        return None, None
    # a miss at period m changes the currents of period m, so the pose of m + 1 is the first that may differ
    assert parted is None or parted >= first_miss + dt - 1e-9, (parted, first_miss)
    return first_miss, parted


def test_realtime_equals_lockstep_up_to_its_first_deadline_miss(tmp_path, domain_ids):
    a, b = domain_ids(2)
    code, out, lock = _run(tmp_path, 'lock', '--mode', 'lockstep', '--experiment', 'step', '--duration', '2.5',
                           domain_id=a)
    assert code == 0, out[-3000:]
    code, out, rt = _run(tmp_path, 'rt', '--mode', 'realtime', '--experiment', 'step', '--duration', '2.5',
                         domain_id=b)
    # 4 (model lost) is accepted: on a loaded 2-core machine a burst of misses may lose the model; the run must
    # still equal lockstep up to its first miss
    assert code in (0, 4) and rt is not None, out[-3000:]
    miss, parted = _compare_with_lockstep(lock, rt)
    print(f'\nrealtime vs lockstep: first deadline miss {miss}, first difference {parted}')
    assert 'first deadline miss at t [s]' in out  # the summary names it


def test_realtime_with_a_stalled_controller_equals_lockstep_up_to_the_first_miss(tmp_path, domain_ids):
    """SIGSTOP of the controller for 0.3 s forces deadline misses: the run equals lockstep until the first one."""
    a, b = domain_ids(2)
    code, out, lock = _run(tmp_path, 'lock', '--mode', 'lockstep', '--experiment', 'hold', '--duration', '3',
                           domain_id=a)
    assert code == 0, out[-3000:]
    result = tmp_path / 'rt.npz'
    launch = Launch('--mode', 'realtime', '--experiment', 'hold', '--duration', '3', '--seed', SEED, '--result',
                    str(result), domain_id=b, cwd=tmp_path / 'rt')
    try:
        assert launch.wait_for(r'started controller', 60), launch.text()[-2000:]
        assert launch.wait_for(r'\[experiment_driver\].*published', 60), launch.text()[-2000:]
        # after the preflight (the first second, judged: misses there would refuse the run)
        assert launch.wait_for(r'realtime preflight', 60), launch.text()[-2000:]
        pid = launch.pids()['controller']
        os.kill(pid, signal.SIGSTOP)
        time.sleep(0.3)  # the fault itself: a 300 ms stall of the controller
        os.kill(pid, signal.SIGCONT)
        code, out = launch.wait(120)
    finally:
        launch.close()
    rt = load_result(result)
    miss, parted = _compare_with_lockstep(lock, rt)
    assert miss is not None, 'a 300 ms controller stall must miss deadlines'
    print(f'\nstalled controller: first deadline miss at {miss:.3f} s, first difference at {parted}')


def test_paced_lockstep_equals_free_lockstep_and_never_runs_ahead(tmp_path, domain_ids):
    a, b = domain_ids(2)
    code, out, free = _run(tmp_path, 'free', '--mode', 'lockstep', '--experiment', 'hold', '--duration', '1.5',
                           domain_id=a)
    assert code == 0, out[-3000:]
    code, out, paced = _run(tmp_path, 'paced', '--mode', 'lockstep', '--rtf', '1', '--experiment', 'hold',
                            '--duration', '1.5', domain_id=b)
    assert code == 0, out[-3000:]
    assert _first_difference(free, paced) is None and len(free['t']) == len(paced['t'])
    rtf = float(paced['real_time_factor'])
    print(f'\npaced lockstep at R = 1: achieved factor {rtf:.4f}')
    assert rtf <= 1.0 + 0.01  # pacing never lets simulated time run ahead of the wall clock


@pytest.mark.parametrize('value', ['-1', 'nan', 'fast', 'inf'])
def test_bad_rtf_is_refused_before_anything_starts(value, domain_id):
    r = subprocess.run([sys.executable, '-m', 'msbs_ros.cli', 'launch', '--domain-id', str(domain_id), '--rtf', value],
                       capture_output=True, text=True, timeout=60, env=ros_env(domain_id))
    assert r.returncode == 2, r.stdout + r.stderr
    assert '--rtf' in r.stderr and 'Traceback' not in r.stderr and 'started' not in r.stdout


def test_a_stopped_node_in_lockstep_is_a_stall_naming_it(tmp_path, domain_id):
    launch = Launch('--mode', 'lockstep', '--experiment', 'hold', '--duration', '600', domain_id=domain_id,
                    cwd=tmp_path)
    try:
        assert launch.wait_for(r'\[experiment_driver\].*published', 60), launch.text()[-2000:]
        pid = launch.pids()['controller']
        time.sleep(0.5)  # let the loop run before the fault
        os.kill(pid, signal.SIGSTOP)
        code, out = launch.wait(60)
    finally:
        launch.close()
    assert code == 5, out[-3000:]
    assert 'stall' in out and 'node controller is not responding' in out, out[-3000:]


def test_a_killed_launcher_leaves_no_process(tmp_path, domain_id):
    launch = Launch('--mode', 'lockstep', '--record', str(tmp_path / 'bag'), domain_id=domain_id, cwd=tmp_path)
    try:
        assert launch.wait_for(r'started amplifier', 60), launch.text()[-2000:]
        children = launch.pids()
        assert {'recorder', 'plant', 'controller'} <= set(children)
        launch.proc.kill()  # SIGKILL: no chance to stop anything itself
        launch.proc.wait(30)
        assert wait_until(lambda: not any(alive(p) for p in children.values()), 20), \
            {n: p for n, p in children.items() if alive(p)}
    finally:
        launch.close()


def _lost(tmp_path, domain_id, name: str, params: str, duration: str) -> tuple[str, dict, str]:
    """A lockstep hold with ``params`` that must lose the model: (its one 'model lost: ' line, result, output)."""
    path = tmp_path / f'{name}.yaml'
    path.write_text(params)
    code, out, result = _run(tmp_path, name, '--mode', 'lockstep', '--experiment', 'hold', '--duration', duration,
                             '--params', str(path), domain_id=domain_id)
    assert code == 4, out[-3000:]
    lines = [line for line in out.splitlines() if line.startswith('model lost: ')]
    assert len(lines) == 1, out[-2000:]
    return lines[0], result, out


def test_a_lost_model_is_exit_4_with_one_line(tmp_path, domain_id):
    line, _, out = _lost(tmp_path, domain_id, 'weak', 'amplifier:\n  ros__parameters:\n    limit: 0.001\n', '2')
    # without authority the model falls: onto a wall, or out of the operating range first
    assert ('touchdown on ' in line or '(operating range)' in line) and ' at t = ' in line, out[-2000:]


def test_a_model_turned_over_is_lost_without_a_touchdown(tmp_path, domain_id):
    # rolled 40 deg with its centre of mass at the operating point: no wall is near, the operating range (30 deg
    # in the rig file) is left at once
    line, result, out = _lost(tmp_path, domain_id, 'rolled', 'plant:\n  ros__parameters:\n    initial_pose: '
                              '[0.0, 0.0, -0.04, 0.6981, 0.0, 0.0]\n', '0.5')
    assert line.startswith('model lost: roll = 40.0 deg, beyond 0.0 +- 30.0 deg'), out[-2000:]
    assert not str(result.get('touchdown', ''))


def test_a_second_graph_on_the_same_domain_is_refused_by_name(tmp_path, domain_id):
    # the first graph paced at R = 1 for as long as the test needs; it is up once its driver has published (after
    # its plant's start checks), so the second one's discovery finds every node of it however loaded the machine
    first = Launch('--mode', 'lockstep', '--rtf', '1', '--experiment', 'hold', '--duration', '600',
                   domain_id=domain_id, cwd=tmp_path / 'a')
    try:
        assert first.wait_for(r'setpoints, .* published', 90), first.text()[-2000:]
        second = Launch('--mode', 'lockstep', '--experiment', 'hold', '--duration', '1', domain_id=domain_id,
                        cwd=tmp_path / 'b')
        try:
            code, out = second.wait(120)
        finally:
            second.close()
    finally:
        first.close()
    assert code == 2, out[-3000:]
    assert 'another graph' in out and '/plant' in out and '--domain-id' in out, out[-2000:]


STRAY = r'''
import math, sys, time, rclpy
from geometry_msgs.msg import PoseWithCovarianceStamped
from sensor_msgs.msg import JointState
from msbs_ros import qos, topics
rclpy.init()
node = rclpy.create_node('stray_currents')
currents = node.create_publisher(JointState, topics.COIL_CURRENTS, qos.profile('stream', 'lockstep'))
poses = node.create_publisher(PoseWithCovarianceStamped, topics.MEASURED_POSE, qos.profile('stream', 'lockstep'))
print('READY', flush=True)
k, sent = 0, 0
end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < end:  # a flood (~1.6k msg/s), hostile currents and NaN poses, stamped on every period
    k += 1
    msg = JointState(name=list(topics.COIL_NAMES), effort=[40.0] * 8)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 10 ** 6, 10 ** 9)
    currents.publish(msg)
    pose = PoseWithCovarianceStamped()
    pose.header.stamp = msg.header.stamp
    pose.pose.pose.position.x = math.nan
    poses.publish(pose)
    sent += 2
    time.sleep(0.001)
print('SENT', sent, flush=True)
'''


def test_a_stray_currents_publisher_is_named_and_not_believed(tmp_path, domain_ids):
    """A script flooding 40 A currents and NaN poses (stamped on every period) during a lockstep run: named on
    /diagnostics, it starves nothing, and the trajectory equals the undisturbed run's."""
    a, b = domain_ids(2)
    code, out, clean = _run(tmp_path, 'clean', '--mode', 'lockstep', '--experiment', 'hold', '--duration', '6',
                            domain_id=a)
    assert code == 0, out[-3000:]
    result = tmp_path / 'dirty.npz'
    # what is tested is that the stray is not believed, not how fast the graph wades through its flood: the stray
    # takes a core of its own, so on a loaded 2-core machine a period may wait longer than the default 2 s
    params = tmp_path / 'patient.yaml'
    params.write_text('plant:\n  ros__parameters:\n    stall_timeout: 20.0\n')
    launch = Launch('--mode', 'lockstep', '--experiment', 'hold', '--duration', '6', '--seed', SEED, '--result',
                    str(result), '--params', str(params), domain_id=b, cwd=tmp_path / 'dirty')
    stray = None
    try:
        assert launch.wait_for(r'\[experiment_driver\].*published', 60), launch.text()[-2000:]
        stray = subprocess.Popen([sys.executable, '-c', STRAY, '4'], env=ros_env(b), stdout=subprocess.PIPE,
                                 text=True)
        assert stray.stdout.readline().startswith('READY')
        code, out = launch.wait(120)
    finally:
        launch.close()
        if stray is not None:
            stray.kill()
            stray.wait()
    assert code == 0, out[-3000:]
    dirty = load_result(result)
    assert _first_difference(clean, dirty) is None and len(clean['t']) == len(dirty['t'])
    assert 'unexpected publisher' in out and 'stray_currents' in out, out[-3000:]
