"""Simulation controls on a launched lockstep graph: step while paused, hold a pause longer than the stall timeout,
pause in mid-run, resume; the run equals the uninterrupted in-process one."""
from __future__ import annotations

import re
import subprocess
import sys
import time

import numpy as np
import pytest
from msbs_core.sim.report import load_result
from msbs_ros.clients.services import parameter_request
from msbs_testing.graph import Launch, Probe, ros_env, wait_until

from msbs_ros import topics

from .test_graph_lockstep import reference

pytestmark = pytest.mark.timeout(300)
STALL = 0.5  # s, the plant's stall_timeout in this test: every pause below lasts longer


class Controls:
    """Clients of the plant's services on the test's probe node; each call waits for its answer."""

    def __init__(self, probe: Probe) -> None:
        from rcl_interfaces.srv import SetParameters
        from std_srvs.srv import SetBool, Trigger

        self.SetBool, self.Trigger = SetBool, Trigger
        self.pause_c = probe.node.create_client(SetBool, topics.PAUSE)
        self.step_c = probe.node.create_client(Trigger, topics.STEP)
        self.reset_c = probe.node.create_client(Trigger, topics.RESET)
        self.param_c = probe.node.create_client(SetParameters, f'/{topics.PLANT}/set_parameters')

    def ready(self, timeout: float) -> bool:
        return wait_until(lambda: all(c.service_is_ready() for c in (self.pause_c, self.step_c, self.reset_c,
                                                                     self.param_c)), timeout)

    @staticmethod
    def _call(client, request, timeout: float = 30.0):
        future = client.call_async(request)
        assert wait_until(future.done, timeout), 'no answer'
        return future.result()

    def pause(self, on: bool = True) -> int:
        """Pause (or resume); the plant's period at that moment."""
        r = self._call(self.pause_c, self.SetBool.Request(data=on))
        assert r.success, r.message
        return int(re.search(r'period (\d+)', r.message).group(1))

    def step(self, n: int) -> None:
        assert self._call(self.param_c, parameter_request({'step_periods': n})).results[0].successful
        r = self._call(self.step_c, self.Trigger.Request())
        assert r.success, r.message

    def reset(self):
        """The reset service's answer (success and message), once the plant gave it."""
        return self._call(self.reset_c, self.Trigger.Request())

    def set_plant(self, **values) -> None:
        assert self._call(self.param_c, parameter_request(values)).results[0].successful


def test_pause_step_resume_equals_the_uninterrupted_run(tmp_path, domain_id):
    params = tmp_path / 'params.yaml'
    params.write_text(f'plant:\n  ros__parameters:\n    start_paused: true\n    stall_timeout: {STALL}\n')
    result_file = tmp_path / 'step.npz'
    probe = Probe(domain_id)
    ctl = Controls(probe)
    try:
        with Launch('--mode', 'lockstep', '--experiment', 'step', '--duration', '3', '--rtf', '1', '--params',
                    str(params), '--result', str(result_file), domain_id=domain_id) as launch:
            assert ctl.ready(90), launch.text()[-3000:]
            assert ctl.pause() == 0  # started paused
            ctl.step(250)
            assert wait_until(lambda: ctl.pause() == 250, 60), 'the step did not run 250 periods'
            cli = subprocess.run([sys.executable, '-m', 'msbs_ros.cli', 'sim-ctl', 'step', '10', '--domain-id',
                                  str(domain_id)], env=ros_env(domain_id), capture_output=True, text=True, timeout=120)
            assert cli.returncode == 0 and 'stepping 10 periods from t = 0.250000 s' in cli.stdout, cli
            assert wait_until(lambda: ctl.pause() == 260, 60), 'msbs sim-ctl step 10 did not run 10 periods'
            time.sleep(3 * STALL)  # a pause longer than the stall timeout (the point of the test, not a sync)
            assert ctl.pause() == 260 and launch.proc.poll() is None, launch.text()[-3000:]
            ctl.pause(False)
            assert wait_until(lambda: ctl.pause() > 260, 30)  # paused again in mid-run (paced at 1x)
            k = ctl.pause()
            assert 260 < k < 3000, k
            time.sleep(3 * STALL)
            assert ctl.pause() == k and launch.proc.poll() is None, launch.text()[-3000:]
            ctl.pause(False)
            code, out = launch.wait(200)
    finally:
        probe.close()
    assert code == 0, out[-3000:]
    assert 'stall' not in out
    r = load_result(result_file)
    traj, _ = reference('step', 3.0, seed=0)
    np.testing.assert_array_equal(r['t'], traj.t)
    diff = np.abs(r['pose'] - traj.pose).max()
    print(f'paused twice, stepped 250 periods: max |graph - in-process| = {diff:.3g}')
    assert diff <= 1e-9


def test_sim_ctl_without_a_graph_says_so(domain_id):
    # the domain of --domain-id, not of the environment, is the one tried and named
    env = {k: v for k, v in ros_env(domain_id).items() if k != 'ROS_DOMAIN_ID'}
    run = subprocess.run([sys.executable, '-m', 'msbs_ros.cli', 'sim-ctl', 'pause', '--domain-id', str(domain_id),
                          '--timeout', '1'], env=env, capture_output=True, text=True, timeout=120)
    assert run.returncode == 3 and topics.PAUSE in run.stdout and 'Traceback' not in run.stderr, run
    assert f'ROS_DOMAIN_ID={domain_id}?' in run.stdout, run.stdout
    run = subprocess.run([sys.executable, '-m', 'msbs_ros.cli', 'bag', 'ctl', 'msbs_bag_player', 'pause',
                          '--domain-id', str(domain_id), '--timeout', '1'], env=env, capture_output=True, text=True,
                         timeout=120)
    assert run.returncode != 0 and f'ROS_DOMAIN_ID={domain_id}?' in run.stdout + run.stderr, run
    assert 'Traceback' not in run.stderr, run
    run = subprocess.run([sys.executable, '-m', 'msbs_ros.cli', 'sim-ctl', 'step', '0'], capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 2 and 'Traceback' not in run.stderr, run
