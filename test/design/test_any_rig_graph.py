"""The node graph with rigs of 6 and 12 coils (MSBS_SIM_CONFIG -> plant.rig_file), on every topology: the
lockstep hold equals the in-process run of the same rig; the scene and the bag's scene picture show the rig's
coils; the device rig holds in realtime (or its preflight refuses the machine) and refuses a device that drives
another number of coils (exit 2)."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from functools import cache

import numpy as np
import pytest
from msbs_core.sim.builders import rig_spec
from msbs_core.sim.report import load_result
from msbs_core.sim.run_config import load_run_config
from msbs_core.sim.simulation import Schedule, Simulation
from msbs_ros.launch.graph import LaunchOptions, device_port
from msbs_ros.process import EXIT_REFUSED
from msbs_testing.graph import Launch, Probe, preflight_refusal, ros_env

from design.rigs import RIGS
from msbs_ros import qos, topics

pytestmark = pytest.mark.timeout(300)

LOCKSTEP_RIGS = ('nodes', 'composed', 'single', 'emulated')  # --rig device runs in realtime only


def _run_config(tmp_path, n: int):
    path = tmp_path / f'run{n}.yaml'
    path.write_text(f'plant:\n  rig_file: {RIGS[n]}\n  table: rig\n')
    return path


@pytest.fixture(scope='module')
def in_process_hold(tmp_path_factory):
    """``in_process_hold(n)``: the pose (N, 6) of the in-process 1 s hold of the rig of ``n`` coils."""
    folder = tmp_path_factory.mktemp('in_process')

    @cache
    def pose(n: int) -> np.ndarray:
        return Simulation(load_run_config(_run_config(folder, n)), seed=0).run(Schedule(1.0)).pose
    return pose


@pytest.mark.parametrize('rig', LOCKSTEP_RIGS)
@pytest.mark.parametrize('n', [6, 12])
def test_lockstep_hold_on_every_topology_equals_the_in_process_run(n, rig, tmp_path, domain_id,
                                                                    in_process_hold):
    cfg_file = _run_config(tmp_path, n)
    result = tmp_path / 'hold.npz'
    launch = Launch('--mode', 'lockstep', '--experiment', 'hold', '--duration', '1', '--rig', rig,
                    '--result', str(result), domain_id=domain_id, env={'MSBS_SIM_CONFIG': str(cfg_file)})
    try:
        code, out = launch.wait(250)
    finally:
        launch.close()
    assert code == 0, out[-3000:]
    r = load_result(result)
    assert r['currents'].shape[1] == n
    pose = in_process_hold(n)
    assert r['pose'].shape == pose.shape
    assert np.abs(r['pose'] - pose).max() <= 1e-9, rig  # the graph equals the in-process run of the same rig


def test_scene_and_bag_picture_show_the_6_coils(tmp_path, domain_id):
    from visualization_msgs.msg import MarkerArray

    cfg_file = _run_config(tmp_path, 6)
    rig = rig_spec(load_run_config(cfg_file))
    bag = tmp_path / 'hold6'
    probe = Probe(domain_id, [(MarkerArray, topics.SCENE, qos.SCENE)])
    try:
        with Launch('--mode', 'lockstep', '--experiment', 'hold', '--duration', '1', '--record', str(bag),
                    domain_id=domain_id, env={'MSBS_SIM_CONFIG': str(cfg_file)}) as launch:
            code, out = launch.wait(250)
        assert code == 0, out[-3000:]
        frames = [m for _, m in probe.received[topics.SCENE]]
    finally:
        probe.close()
    assert frames, 'no scene published during the run'
    coloured = 0
    for frame in frames:
        coils = [m for m in frame.markers if m.ns == 'coils']
        assert [len(coils), len(rig.coils)] == [6, 6]
        for m, c in zip(coils, rig.coils, strict=True):
            p = m.pose.position
            np.testing.assert_array_equal([p.x, p.y, p.z], c.center)
        coloured += all(m.color.a == pytest.approx(0.8) for m in coils)  # coloured by the 6 currents
    assert coloured, 'the coils were never coloured by their currents'

    from msbs_core.sim.scene_plot import draw_scene
    from msbs_ros.bag.scene import scene_of, state_at

    state = state_at(bag)
    assert state.currents is not None and len(state.currents) == 6
    shapes = scene_of(state, cfg_file)
    coil_shapes = [s for s in shapes if s.group == 'coils']
    assert [s.name for s in coil_shapes] == [c.name for c in rig.coils]
    assert all(s.color[3] == pytest.approx(0.8) for s in coil_shapes)  # coloured: the bag's 6 currents were used
    fig, rig_ax, _ = draw_scene(shapes)
    assert {ln.get_gid() for ln in rig_ax.get_lines()} >= {c.name for c in rig.coils}
    import matplotlib.pyplot as plt
    plt.close(fig)
    png = tmp_path / 'scene6.png'
    plot = [sys.executable, '-m', 'msbs_ros.cli', 'bag', 'plot', str(bag), '--scene', '-o', str(png)]
    env = {k: v for k, v in os.environ.items() if k != 'MSBS_SIM_CONFIG'}
    run = subprocess.run([*plot, '--config', str(cfg_file)], capture_output=True, text=True, timeout=120, env=env)
    assert run.returncode == 0 and 'warning' not in run.stderr, run.stderr
    assert png.stat().st_size > 10_000
    # without the run's configuration: the paper rig is drawn, and the picture says the currents are not its coils
    run = subprocess.run(plot, capture_output=True, text=True, timeout=120, env=env)
    assert run.returncode == 0, run.stderr
    assert '6 currents recorded, the rig has 8 coils: drawn uncoloured' in run.stderr


@pytest.mark.parametrize('n', [6, 12])
def test_device_rig_holds_a_rig_of_n_coils_in_realtime(n, tmp_path, domain_id, in_process_hold):
    """Run with the rig node's preflight: on a machine that cannot carry the round trip in the period the launch is
    refused (exit 2, one line, currents ramped to zero) and the hold is not judged (skipped, with the figures)."""
    cfg_file = _run_config(tmp_path, n)
    result = tmp_path / 'hold.npz'
    launch = Launch('--mode', 'realtime', '--experiment', 'hold', '--duration', '1', '--rig', 'device',
                    '--result', str(result), domain_id=domain_id, env={'MSBS_SIM_CONFIG': str(cfg_file)},
                    preflight=True)
    try:
        code, out = launch.wait(250)
    finally:
        launch.close()
    assert f'{n} coils' in out  # the device emulator drives the run's rig
    if code == EXIT_REFUSED:
        line = preflight_refusal(out, 'rig', r'1 period of 1 ms')
        pytest.skip(f'the hold is not judged on this machine now: {line}')
    assert code == 0, out[-3000:]
    assert re.search(r'\[rig\]: realtime preflight passed: round trip', out), out[-3000:]
    r = load_result(result)
    assert r['currents'].shape[1] == n
    eq = in_process_hold(n)[-1]
    # realtime on a shared machine: held (no touchdown, exit 0) near the in-process equilibrium, loosely
    assert np.abs(r['pose'][:, :3] - eq[:3]).max() < 2e-3
    assert np.abs(r['pose'][:, 3:] - eq[3:]).max() < np.radians(3.0)


def test_the_rig_nodes_preflight_refuses_a_round_trip_over_its_budget(tmp_path, domain_id):
    """More slack asked than the rig node's one-period budget holds: refused on any machine, in one line, before
    the experiment is played."""
    params = tmp_path / 'params.yaml'
    params.write_text('rig:\n  ros__parameters:\n    preflight_slack: 0.002\n')
    with Launch('--mode', 'realtime', '--experiment', 'hold', '--duration', '3', '--rig', 'device', '--params',
                str(params), domain_id=domain_id, cwd=tmp_path, preflight=True) as launch:
        code, out = launch.wait(200)
    assert code == EXIT_REFUSED, out[-3000:]
    preflight_refusal(out, 'rig', r'1 period of 1 ms, 2 ms slack asked')
    assert 'RMSE' not in out  # no run was played


def test_a_device_driving_another_number_of_coils_is_refused(tmp_path, domain_id):
    port = device_port(LaunchOptions(domain_id=domain_id))
    device = subprocess.Popen([sys.executable, '-m', 'msbs_ros.hardware.device_emulator', '--port', str(port)],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                              env={k: v for k, v in ros_env(domain_id).items() if k != 'MSBS_SIM_CONFIG'})
    try:
        assert '8 coils' in device.stdout.readline()  # listening: the shipped paper rig
        launch = Launch('--mode', 'realtime', '--experiment', 'hold', '--duration', '1', '--rig', 'device',
                        '--device-host', '127.0.0.1', domain_id=domain_id,
                        env={'MSBS_SIM_CONFIG': str(_run_config(tmp_path, 6))})
        try:
            code, out = launch.wait(200)
        finally:
            launch.close()
    finally:
        device.terminate()
        said, _ = device.communicate(timeout=30)
    assert code == 2, out[-3000:]
    last = [ln for ln in out.splitlines() if ln.startswith('msbs launch: error')]
    assert last and re.search(r'drives 8 coils;.*rig6\.yaml\) has 6', last[-1]), out[-3000:]
    assert 'carries 6 coil currents; this device drives 8 coils: not applied' in said
