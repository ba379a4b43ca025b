"""Two rigs in one ROS domain, each in its own namespace (msbs launch --namespace): no cross-talk, each run equals
its lone in-process run; their topics and services live under their namespaces."""
from __future__ import annotations

import numpy as np
import pytest
from msbs_core.sim.report import load_result
from msbs_testing.graph import Launch, Probe, wait_until

from .test_graph_lockstep import reference

pytestmark = pytest.mark.timeout(300)


def test_two_namespaced_rigs_in_one_domain_do_not_interfere(tmp_path, domain_id):
    runs = {'rig1': 1, 'rig2': 2}  # namespace -> seed: cross-talk would mix two different noise streams
    probe = Probe(domain_id)
    try:
        launches = {ns: Launch('--mode', 'lockstep', '--experiment', 'hold', '--duration', '3', '--seed', str(s),
                               '--namespace', ns, '--result', str(tmp_path / f'{ns}.npz'), domain_id=domain_id)
                    for ns, s in runs.items()}
        try:
            for launch in launches.values():
                assert launch.read_until(r'\[launch\] started plant', 120), launch.text()[-2000:]
            seen: dict[str, set] = {'topics': set(), 'services': set()}

            def both_namespaced() -> bool:  # both graphs' names, as a third party on the domain sees them
                seen['topics'] |= {name for name, _ in probe.node.get_topic_names_and_types()}
                seen['services'] |= {name for name, _ in probe.node.get_service_names_and_types()}
                return all(f'/{ns}/msbs/plant/pose' in seen['topics'] and f'/{ns}/msbs/plant/pause' in seen['services']
                           for ns in runs)
            names_ok = wait_until(both_namespaced, 60)
            outcomes = {ns: launch.wait(200) for ns, launch in launches.items()}
        finally:
            for launch in launches.values():
                launch.close()
    finally:
        probe.close()
    for ns, (code, out) in outcomes.items():
        assert code == 0, f'{ns}: ' + out[-3000:]
    assert names_ok, sorted(seen['topics'])
    assert '/msbs/plant/pose' not in seen['topics']  # nothing in the root namespace
    assert '/rig1/clock' in seen['topics'] and '/rig2/clock' in seen['topics']
    for ns, seed in runs.items():
        r = load_result(tmp_path / f'{ns}.npz')
        traj, _ = reference('hold', 3.0, seed)
        assert np.abs(r['pose'] - traj.pose).max() <= 1e-9, ns

