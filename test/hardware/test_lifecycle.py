"""The rig node as a managed node, driven here with plain ``lifecycle_msgs`` service calls (no client of the
project's): unconfigured -> configure -> inactive -> activate -> active (periods run) -> deactivate -> inactive
(periods stop) -> activate again (periods resume) -> deactivate -> cleanup -> unconfigured -> shutdown ->
finalized, the process then ending with 0; a transition the state does not allow is refused and changes nothing;
every transition is announced on ``~/transition_event``.  Then ``msbs lifecycle`` on a launch, which drives the
start-up transitions itself."""
from __future__ import annotations

import subprocess
import sys

import pytest
from msbs_ros.launch.graph import LaunchOptions, node_argv
from msbs_testing.graph import Launch, Probe, ros_env, wait_until

from msbs_ros import qos, topics

pytestmark = pytest.mark.timeout(300)
NODE = f'/{topics.RIG_NODE}'


class Lifecycle:
    """The standard services of the managed node, called from the probe; each call waits for its answer."""

    def __init__(self, probe: Probe) -> None:
        from lifecycle_msgs.srv import ChangeState, GetAvailableStates, GetAvailableTransitions, GetState

        self.ChangeState = ChangeState
        node = probe.node
        self.get_c = node.create_client(GetState, f'{NODE}/get_state')
        self.change_c = node.create_client(ChangeState, f'{NODE}/change_state')
        self.states_c = node.create_client(GetAvailableStates, f'{NODE}/get_available_states')
        self.transitions_c = node.create_client(GetAvailableTransitions, f'{NODE}/get_available_transitions')
        self.clients = (self.get_c, self.change_c, self.states_c, self.transitions_c)

    def ready(self, timeout: float) -> bool:
        return wait_until(lambda: all(c.service_is_ready() for c in self.clients), timeout)

    @staticmethod
    def _call(client, request, timeout: float = 30.0):
        future = client.call_async(request)
        assert wait_until(future.done, timeout), f'{client.srv_name}: no answer within {timeout} s'
        return future.result()

    def state(self) -> str:
        return self._call(self.get_c, self.get_c.srv_type.Request()).current_state.label

    def states(self) -> set[str]:
        return {s.label for s in self._call(self.states_c, self.states_c.srv_type.Request()).available_states}

    def transitions(self) -> set[str]:
        return {t.transition.label for t in
                self._call(self.transitions_c, self.transitions_c.srv_type.Request()).available_transitions}

    def change(self, label: str) -> bool:
        from lifecycle_msgs.msg import Transition

        return self._call(self.change_c, self.ChangeState.Request(transition=Transition(label=label))).success


def _rig_reports(probe: Probe) -> list[dict[str, str]]:
    out = []
    for _t, msg in probe.received[topics.DIAGNOSTICS]:
        for status in msg.status:
            if status.name.split(':')[0] == topics.RIG_NODE:
                out.append({kv.key: kv.value for kv in status.values})
    return out


def _poses(probe: Probe) -> int:
    return len(probe.received[topics.TRUE_POSE])


def test_a_full_cycle_through_the_standard_lifecycle_services(tmp_path, domain_id):
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from lifecycle_msgs.msg import TransitionEvent

    argv = node_argv(topics.RIG_NODE, LaunchOptions(mode='realtime'), {'implementation': 'emulated',
                                                                      'autostart': False})
    (tmp_path / 'home').mkdir()
    proc = subprocess.Popen(argv, env=ros_env(domain_id, HOME=str(tmp_path / 'home')), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    probe = Probe(domain_id, [(TransitionEvent, f'{NODE}/transition_event', 10),
                              (PoseStamped, topics.TRUE_POSE, qos.profile('stream', 'realtime')),
                              (DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS)])
    try:
        life = Lifecycle(probe)
        assert life.ready(60), 'the rig node\'s lifecycle services never appeared'
        assert life.state() == 'unconfigured'  # autostart false: it waits
        assert {'unconfigured', 'inactive', 'active', 'finalized'} <= life.states()
        assert life.transitions() == {'configure', 'shutdown'}
        assert not life.change('activate')  # not from unconfigured: refused, nothing changed
        assert life.state() == 'unconfigured' and _poses(probe) == 0

        assert life.change('configure') and life.state() == 'inactive'
        assert life.transitions() >= {'activate', 'cleanup', 'shutdown'}
        assert life.change('activate') and life.state() == 'active'
        assert probe.wait_for(topics.TRUE_POSE, 100, 60), 'active, yet no periods ran'

        assert life.change('deactivate') and life.state() == 'inactive'
        # stopped: no pose between two of the node's reports that both say inactive (a second apart; the poses
        # in flight at the deactivation arrive before the later of them)
        assert wait_until(lambda: sum(r.get('lifecycle') == 'inactive' for r in _rig_reports(probe)) >= 1, 30)
        seen = sum(r.get('lifecycle') == 'inactive' for r in _rig_reports(probe))
        assert wait_until(lambda: sum(r.get('lifecycle') == 'inactive' for r in _rig_reports(probe)) >= seen + 1, 30)
        before = _poses(probe)
        assert wait_until(lambda: sum(r.get('lifecycle') == 'inactive' for r in _rig_reports(probe)) >= seen + 2, 30)
        assert _poses(probe) == before, 'inactive, yet the rig published poses'

        assert life.change('activate') and life.state() == 'active'
        assert probe.wait_for(topics.TRUE_POSE, before + 100, 60), 'activated again, yet the periods did not resume'
        assert life.change('deactivate') and life.change('cleanup') and life.state() == 'unconfigured'
        assert life.change('shutdown')
        assert proc.wait(60) == 0  # finalized: the node leaves
        events = [(m.start_state.label, m.goal_state.label) for _t, m in probe.received[f'{NODE}/transition_event']]
        for step in (('unconfigured', 'configuring'), ('configuring', 'inactive'), ('inactive', 'activating'),
                     ('activating', 'active'), ('active', 'deactivating'), ('deactivating', 'inactive'),
                     ('inactive', 'cleaningup'), ('cleaningup', 'unconfigured'), ('unconfigured', 'shuttingdown'),
                     ('shuttingdown', 'finalized')):
            assert step in events, (step, events)
    finally:
        probe.close()
        if proc.poll() is None:
            proc.kill()
        out = proc.communicate(timeout=30)[0]
    assert 'unconfigured: waiting for configure and activate' in out, out[-2000:]


def test_a_launch_drives_the_rig_node_and_msbs_lifecycle_reads_and_steers_it(tmp_path, domain_id):
    def lifecycle(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, '-m', 'msbs_ros.cli', 'lifecycle', topics.RIG_NODE, *args,
                               '--domain-id', str(domain_id), '--timeout', '60'], env=ros_env(domain_id),
                              capture_output=True, text=True, timeout=120)

    with Launch('--mode', 'realtime', '--rig', 'emulated', '--no-scene', domain_id=domain_id,
                cwd=tmp_path / 'run') as launch:
        assert launch.wait_for(r'lifecycle_manager: /rig: activate done', 120), launch.text()[-3000:]
        assert launch.wait_for(r'\[rig\].*first period', 60), launch.text()[-3000:]
        got = lifecycle('get')
        assert got.returncode == 0 and got.stdout.strip() == 'active', got
        listed = lifecycle('list')
        assert listed.returncode == 0 and '- deactivate -> deactivating' in listed.stdout, listed
        refused = lifecycle('set', 'configure')
        assert refused.returncode == 1 and 'transition configure failed (the node is active' in refused.stderr, refused
        done = lifecycle('set', 'deactivate')
        assert done.returncode == 0 and 'Transitioning successful' in done.stdout, done
        assert lifecycle('get').stdout.strip() == 'inactive'
        assert launch.proc.poll() is None, launch.text()[-3000:]  # an inactive rig is no death: the launch goes on
