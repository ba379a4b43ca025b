"""The conformance suite run on the shipped rig implementations, each behind the same controller.

For each of --rig nodes (plant, laser_sensor, amplifier processes), emulated (the rig node with the emulated rig
behind the lifecycle) and device (the rig node talking UDP to the device emulator): launch the graph in realtime
holding the model, check the topic contract (names, types, QoS, rates, units, frames, diagnostics, start-up),
then kill the controller and check the rig's timeout behaviour (currents to zero) and shutdown (the launch
names the dead node, exits 1, no process left).  The streams are judged from the launch's bag: its recorder runs
under SCHED_FIFO beside the chain and keeps every message, where a normal-priority probe on a loaded machine
loses most of a 1 kHz stream (what a probe hears is only used to see the loop close and the nodes report).  The
launch honours the rig's realtime preflight: on a machine that cannot hold the rig's deadlines now the test checks
the refusal and is skipped with its figures.
"""
from __future__ import annotations

import re
import signal
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from msbs_core.sim.builders import current_limit, model_spec
from msbs_core.sim.run_config import load_run_config
from msbs_ros.process import EXIT_REFUSED
from msbs_testing import conformance as cf
from msbs_testing.graph import PREFLIGHT_REFUSAL, Launch, Probe, alive, preflight_refusal, read_bag
from sensor_msgs.msg import JointState

from msbs_ros import qos, topics

NODES = {'nodes': ('plant', 'laser_sensor', 'controller', 'amplifier'), 'emulated': ('rig', 'controller'),
         'device': ('rig', 'controller')}


def _skip_if_refused(launch: Launch) -> None:
    """The launch's preflight refused the machine (exit 2, its one line): skip, naming the figures."""
    if launch.proc.poll() is None and not re.search(PREFLIGHT_REFUSAL, launch.text()):
        return
    code, out = launch.wait(60)
    assert code == EXIT_REFUSED, out[-3000:]
    pytest.skip(f'the contract is not judged on this machine now: {preflight_refusal(out, "(plant|rig)")}')


@pytest.mark.parametrize('rig', ['nodes', 'emulated', 'device'])
def test_rig_implementation_conforms(rig, tmp_path, domain_id):
    cfg = load_run_config()
    stream = qos.profile('stream', 'realtime')
    probe = Probe(domain_id, [(JointState, topics.COIL_CURRENTS, stream),
                              (DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS)])
    bag_path = tmp_path / 'bag'
    # what is checked is the contract, not how a loaded machine schedules the device link: the device rig gets a
    # device silence of 0.5 s before its fault (default 50 ms; the fault itself is tested in test_units.py)
    params = tmp_path / 'patient.yaml'
    params.write_text('rig:\n  ros__parameters:\n    device_timeout: 0.5\n')
    extra = ('--params', str(params)) if rig == 'device' else ()
    # the hold outlasts the checks: the run ends by the controller's kill
    # the contract is judged on a machine that can run the rig now (on one that cannot, the recorder and the
    # probe lose whole streams): the launch honours the rig's preflight, and a refusal (exit 2, one line with the
    # figures) skips the rest
    launch = Launch('--mode', 'realtime', '--experiment', 'hold', '--duration', '300', '--rig', rig, '--linger',
                    '1.0', '--record', str(bag_path), *extra, domain_id=domain_id, cwd=tmp_path, preflight=True)
    try:
        t_first = None
        deadline = time.monotonic() + 25
        while time.monotonic() < deadline and t_first is None:
            # the loop is closed once the controller's commands come back as currents after the driver started
            if probe.received.get(topics.COIL_CURRENTS) and 'setpoints' in launch.text() \
                    and len(probe.received[topics.COIL_CURRENTS]) > 5:
                t_first = probe.received[topics.COIL_CURRENTS][-1][0]
            time.sleep(0.05)
        if t_first is None:
            _skip_if_refused(launch)
        assert t_first is not None, 'start-up: loop not closed within 25 s\n' + launch.text()[-3000:]
        startup = t_first - launch.t0
        time.sleep(2.5)
        # /diagnostics is 1 Hz and the probe's match with each node is a discovery of its own (0.15 s or 2.7 s
        # here): give every node up to 10 s to be heard before judging
        deadline = time.monotonic() + 10
        while cf.check_diagnostics(probe.received, NODES[rig]) and time.monotonic() < deadline:
            time.sleep(0.1)
        _skip_if_refused(launch)
        problems = cf.check_names_types_qos(probe.node, cf.RIG_TOPICS + cf.TRUTH_TOPICS)
        problems += cf.check_diagnostics(probe.received, NODES[rig])
        assert launch.proc.poll() is None, f'the launch ended before the checks ({launch.proc.returncode}):\n' \
            + launch.text()[-3000:]
        t_kill = launch.signal('controller', signal.SIGKILL)
        code, out = launch.wait(timeout=30)
        received = cf.bag_samples(read_bag(bag_path))
        held = {topic: [(t, m) for t, m in rows if t < t_kill] for topic, rows in received.items()}
        rate_problems, rates = cf.check_rates(held, cfg['control']['rate'], min_fraction=0.5)
        problems += rate_problems
        problems += cf.check_units_frames(held, current_limit(cfg), model_spec(cfg).equilibrium)
        wd_problems, zero_after = cf.check_watchdog(received, t_kill)
        problems += wd_problems
        print(f'\nconformance [{rig}]: start-up {startup:.2f} s to a closed loop; rates '
              + ', '.join(f'{k} {v:.0f}/s' for k, v in rates.items())
              + f'; currents < 1 mA {zero_after * 1e3 if zero_after else float("nan"):.0f} ms after the controller '
              'was killed')
        assert not problems, '\n'.join(problems) + '\n' + out[-3000:]
        assert code == 1 and 'node controller died' in out, out[-3000:]
        assert not [n for n, pid in launch.pids().items() if alive(pid)], 'processes left after shutdown'
    finally:
        launch.close()
        probe.close()
