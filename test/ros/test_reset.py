"""Reset of a launched graph (``/msbs/plant/reset``): back to the initial state at t = 0 with every node reset, and
a second run equal to the first bit for bit; refused, naming the node, when a node does not acknowledge."""
from __future__ import annotations

import signal
import subprocess
import sys

import numpy as np
import pytest
from msbs_core.components import rotation
from msbs_core.sim.report import load_result
from msbs_ros.node_defaults import component_defaults
from msbs_testing.graph import Launch, Probe, ros_env, values, wait_until
from rosgraph_msgs.msg import Clock

from msbs_ros import qos, topics

from .test_graph_lockstep import reference
from .test_sim_controls import Controls

pytestmark = pytest.mark.timeout(400)
N = 700  # periods of each run: past the step experiment's first setpoint change at 0.5 s
DT_NS = 1_000_000


class Poses:
    """The true poses and /clock the probe received, in arrival order."""

    def __init__(self, probe: Probe, mode: str = 'lockstep') -> None:
        from geometry_msgs.msg import PoseStamped

        self.probe = probe
        probe.subscribe(PoseStamped, topics.TRUE_POSE, qos.profile('stream', mode))
        probe.subscribe(Clock, topics.CLOCK, qos.CLOCK)

    def all(self) -> list[tuple[int, tuple[float, ...]]]:
        out = []
        for _, m in list(self.probe.received[topics.TRUE_POSE]):
            p, o = m.pose.position, m.pose.orientation
            out.append((m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, (p.x, p.y, p.z, o.x, o.y, o.z, o.w)))
        return out

    def count(self) -> int:
        return len(self.probe.received[topics.TRUE_POSE])

    def clock_ns(self) -> int | None:
        got = self.probe.received[topics.CLOCK]
        return None if not got else got[-1][1].clock.sec * 10**9 + got[-1][1].clock.nanosec


def initial_pose7() -> tuple[float, ...]:
    pose = [float(v) for v in component_defaults('plant')['initial_pose']]
    return (*pose[:3], *(float(c) for c in rotation.quat_from_rpy(*pose[3:])))


def run_reset_run(launch: Launch, ctl: Controls, poses: Poses) -> None:
    """Started paused: N periods, reset (pose and /clock back to t = 0, still paused), N periods again; the two
    runs equal bit for bit."""
    assert ctl.ready(90), launch.text()[-3000:]
    assert ctl.pause() == 0  # started paused
    ctl.step(N)
    assert wait_until(lambda: poses.count() >= N + 1, 120), launch.text()[-3000:]
    first = poses.all()
    assert [ns for ns, _ in first] == [k * DT_NS for k in range(N + 1)]
    assert wait_until(lambda: poses.clock_ns() == N * DT_NS, 30), poses.clock_ns()
    r = ctl.reset()
    assert r.success and 'epoch 1' in r.message and 'paused' in r.message, r.message
    for node in ('/laser_sensor', '/controller', '/amplifier'):
        assert node in r.message, r.message  # every chain node acknowledged
    assert wait_until(lambda: poses.count() >= N + 2, 30), launch.text()[-3000:]
    ns, pose = poses.all()[N + 1]
    assert ns == 0 and pose == initial_pose7() == first[0][1]  # exactly the initial pose
    assert wait_until(lambda: poses.clock_ns() == 0, 30), poses.clock_ns()
    assert ctl.pause() == 0  # still paused, at period 0
    ctl.step(N)
    assert wait_until(lambda: poses.count() >= 2 * N + 2, 120), launch.text()[-3000:]
    second = poses.all()[N + 1:]
    assert len(second) == N + 1 and [ns for ns, _ in second] == [ns for ns, _ in first]
    diff = max(max(abs(a - b) for a, b in zip(p, q)) for (_, p), (_, q) in zip(first, second))
    print(f'\nsecond run after the reset vs the first, {N} periods: max |difference| = {diff:.3g}')
    assert second == first  # bit for bit: the sensor's noise re-seeded, every filter and delay line emptied


def test_reset_repeats_the_step_experiment_on_separate_nodes(tmp_path, domain_id):
    """--rig nodes with the experiment driver: the second run equals the first, and the driver's result (of the run
    after the reset) equals the in-process run bit for bit."""
    params = tmp_path / 'params.yaml'
    params.write_text('plant:\n  ros__parameters:\n    start_paused: true\n')
    result_file = tmp_path / 'step.npz'
    probe = Probe(domain_id)
    poses, ctl = Poses(probe), Controls(probe)
    try:
        with Launch('--mode', 'lockstep', '--rig', 'nodes', '--experiment', 'step', '--duration', '1', '--params',
                    str(params), '--result', str(result_file), domain_id=domain_id) as launch:
            run_reset_run(launch, ctl, poses)
            ctl.pause(False)
            code, out = launch.wait(200)
    finally:
        probe.close()
    assert code == 0, out[-3000:]
    r = load_result(result_file)
    traj, _ = reference('step', 1.0, seed=0)
    np.testing.assert_array_equal(r['t'], traj.t)
    assert np.abs(r['pose'] - traj.pose).max() <= 1e-9


def test_reset_composed_and_refused_when_a_node_does_not_acknowledge(tmp_path, domain_id):
    """--rig composed, no experiment: reset and repeat; then with the controller stopped (SIGSTOP) the reset fails
    at reset_timeout naming it, and succeeds once it runs again (``msbs sim-ctl reset``); a reset while running
    repeats the first run too."""
    params = tmp_path / 'params.yaml'
    params.write_text('plant:\n  ros__parameters:\n    start_paused: true\n    reset_timeout: 1.0\n')
    probe = Probe(domain_id)
    poses, ctl = Poses(probe), Controls(probe)
    try:
        with Launch('--mode', 'lockstep', '--rig', 'composed', '--params', str(params), domain_id=domain_id) as launch:
            run_reset_run(launch, ctl, poses)
            launch.signal('controller', signal.SIGSTOP)
            try:
                r = ctl.reset()
            finally:
                launch.signal('controller', signal.SIGCONT)
            assert not r.success and 'incomplete' in r.message and '/controller' in r.message, r.message
            assert '/laser_sensor' not in r.message.split('from ')[1], r.message  # only the silent node is named
            cli = subprocess.run([sys.executable, '-m', 'msbs_ros.cli', 'sim-ctl', 'reset', '--domain-id',
                                  str(domain_id), '--timeout', '60'], env=ros_env(domain_id), capture_output=True,
                                 text=True, timeout=120)
            assert cli.returncode == 0 and 'epoch 3' in cli.stdout and 'paused' in cli.stdout, cli
            assert ctl.pause() == 0 and launch.proc.poll() is None, launch.text()[-3000:]
            first = poses.all()[:N + 1]
            ctl.pause(False)  # a reset while running: messages of the old epoch are still in flight
            assert wait_until(lambda: poses.all()[-1][0] > 300 * DT_NS, 60), launch.text()[-3000:]
            mark = poses.count()
            r = ctl.reset()
            assert r.success and 'epoch 4' in r.message and 'running' in r.message, r.message

            def new_epoch() -> list:
                after = poses.all()[mark:]
                starts = [i for i, (ns, _) in enumerate(after) if ns == 0]
                return after[starts[0]:] if starts else []
            assert wait_until(lambda: len(new_epoch()) >= N + 1, 120), launch.text()[-3000:]
            assert new_epoch()[:N + 1] == first  # the run after a reset in mid-run equals the first too
    finally:
        probe.close()
    assert 'Traceback' not in launch.text()


def test_reset_while_paused_in_realtime_holds_the_model(domain_id):
    """Realtime (composed, the default): pause, reset; the pose of t = 0 is published and held (the plant reports
    period 0, paused, over two reports); a resume runs the new epoch.  No timing is asserted."""
    from diagnostic_msgs.msg import DiagnosticArray

    probe = Probe(domain_id)
    poses, ctl = Poses(probe, 'realtime'), Controls(probe)
    probe.subscribe(DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS)

    def plant_reports() -> list[dict[str, str]]:
        return [values(st) for _, m in list(probe.received[topics.DIAGNOSTICS]) for st in m.status
                if st.name.startswith(f'{topics.PLANT}:')]
    try:
        with Launch('--mode', 'realtime', domain_id=domain_id) as launch:
            assert ctl.ready(90), launch.text()[-3000:]
            assert wait_until(lambda: poses.count() > 300, 90), launch.text()[-3000:]
            ctl.pause()
            before = poses.count()
            r = ctl.reset()
            assert r.success and 'epoch 1' in r.message and 'paused' in r.message, r.message
            assert wait_until(lambda: any(ns == 0 for ns, _ in poses.all()[before:]), 30), launch.text()[-3000:]
            after = poses.all()[before:]
            at = next(i for i, (ns, _) in enumerate(after) if ns == 0)
            assert after[at][1] == initial_pose7()
            reports = len(plant_reports())
            assert wait_until(lambda: len(plant_reports()) >= reports + 2, 30), launch.text()[-3000:]
            last = plant_reports()[-1]
            assert (last['epoch'], last['periods'], last['paused']) == ('1', '0', 'true'), last
            assert all(ns == 0 for ns, _ in poses.all()[before + at:])  # held: no period ran since the reset
            ctl.pause(False)
            assert wait_until(lambda: poses.all()[-1][0] >= 100 * DT_NS, 60), launch.text()[-3000:]
    finally:
        probe.close()
