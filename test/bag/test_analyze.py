"""analyze/plot on a synthetic step run written as a bag: the RMSE equals step_rmse on the same arrays."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from msbs_ros.bag.analyze import analyze_bag, format_table, plot_bag
from msbs_ros.bag.errors import BagError
from msbs_ros.bag.storage import BagWriter
from rosbags.typesys import Stores, get_typestore

from msbs_ros import topics as itf

pytest.importorskip('msbs_core.sim.experiments')
from msbs_core.components.rotation import quat_from_rpy
from msbs_core.sim.experiments import step_rmse
from msbs_core.sim.simulation import Trajectory

TS = get_typestore(Stores.ROS2_JAZZY)
PS = 'geometry_msgs/msg/PoseStamped'
DT, SETTLE, HOLD = 0.002, 0.1, 0.2
AMP = np.array([1e-3, 1e-3, 1e-3, 0.01, 0.01, 0.01])
EQ = np.array([0.0, 0.0, 0.002, 0.0, 0.0, 0.0])


def pose_msg(t: float, p: np.ndarray):
    T = TS.types
    q = quat_from_rpy(*p[3:])
    header = T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](sec=int(t), nanosec=round((t % 1) * 1e9)),
                                      frame_id=itf.RIG_FRAME)
    pose = T['geometry_msgs/msg/Pose'](position=T['geometry_msgs/msg/Point'](x=p[0], y=p[1], z=p[2]),
                                       orientation=T['geometry_msgs/msg/Quaternion'](x=q[0], y=q[1], z=q[2], w=q[3]))
    return TS.serialize_cdr(T[PS](header=header, pose=pose), PS)


@pytest.fixture(scope='module')
def step_run(tmp_path_factory) -> tuple[Path, Trajectory, list]:
    t = np.round(np.arange(0, SETTLE + 12 * HOLD, DT), 9)
    sp = np.tile(EQ, (len(t), 1))
    windows = []
    for j in range(6):
        t0 = SETTLE + 2 * HOLD * j
        sp[(t >= t0 - 1e-9) & (t < t0 + HOLD - 1e-9), j] += AMP[j]
        windows.append((j, t0, t0 + 2 * HOLD))
    pose = np.empty_like(sp)  # first-order lag, 20 ms, plus a deterministic ripple
    pose[0] = EQ
    for k in range(1, len(t)):
        pose[k] = pose[k - 1] + (sp[k - 1] - pose[k - 1]) * DT / 0.02
    pose += 1e-5 * np.sin(np.arange(len(t)))[:, None]
    folder = tmp_path_factory.mktemp('an')
    bag = folder / 'step_run'
    for path, ns in ((bag, ''), (folder / 'step_run_rig2', '/rig2')):  # the second as `--namespace rig2` names it
        with BagWriter(path, 'mcap') as w:
            msgdef, _ = TS.generate_msgdef(PS, ros_version=2)
            hp = w.add_topic(ns + itf.TRUE_POSE, PS, msgdef, TS.hash_rihs01(PS))
            hs = w.add_topic(ns + itf.SETPOINT, PS, msgdef, TS.hash_rihs01(PS))
            for k, tk in enumerate(t):
                if k == 0 or np.any(sp[k] != sp[k - 1]):  # setpoints on change, as the driver publishes them
                    w.write(hs, int(tk * 1e9), pose_msg(tk, sp[k]))
                w.write(hp, int(tk * 1e9) + 1, pose_msg(tk, pose[k]))
    # a run reset once (msbs sim-ctl reset): the true pose again from t = 0, logged after the first; the
    # setpoints, published once ahead, apply to both epochs
    with BagWriter(folder / 'step_run_reset', 'mcap') as w:
        msgdef, _ = TS.generate_msgdef(PS, ros_version=2)
        hp = w.add_topic(itf.TRUE_POSE, PS, msgdef, TS.hash_rihs01(PS))
        hs = w.add_topic(itf.SETPOINT, PS, msgdef, TS.hash_rihs01(PS))
        for k, tk in enumerate(t):
            if k == 0 or np.any(sp[k] != sp[k - 1]):
                w.write(hs, int(tk * 1e9), pose_msg(tk, sp[k]))
        later = int((t[-1] + 1.0) * 1e9)
        for epoch_pose, offset in ((pose, 0), (pose.copy(), later)):
            for k, tk in enumerate(t):
                w.write(hp, offset + int(tk * 1e9) + 1, pose_msg(tk, epoch_pose[k]))
    nan = np.full((len(t), 6), np.nan)
    traj = Trajectory(t=t, pose=pose, measured=nan, setpoint=sp, demand=nan, estimate=nan,
                      commands=np.full((len(t), 8), np.nan), currents=np.full((len(t), 8), np.nan), external=nan,
                      saturated=np.zeros(len(t), bool), events=[], dt=DT)
    return bag, traj, windows


def test_analyze_gives_the_numbers_of_the_sim_core(step_run):
    bag, traj, windows = step_run
    expected = step_rmse(traj, windows)
    got = analyze_bag(bag)
    assert set(got) == {'x', 'y', 'z', 'roll', 'pitch', 'yaw'}
    for name, value in expected.items():
        assert got[name] == pytest.approx(value, rel=1e-6), name
    assert got['x'] > 1e-4  # a real lag error, not zero
    assert 'mm' in format_table(got) and 'deg' in format_table(got)


def test_plot_writes_fig14(step_run, tmp_path):
    bag, _, _ = step_run
    (png,) = plot_bag(bag, tmp_path)
    assert png.name == 'fig14_step.png' and png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_a_namespaced_run_is_analysed_with_its_namespace_and_named_without_it(step_run):
    bag, _, _ = step_run
    spaced = bag.with_name('step_run_rig2')
    assert analyze_bag(spaced, namespace='rig2') == analyze_bag(bag)
    assert analyze_bag(spaced, namespace='/rig2/') == analyze_bag(bag)
    with pytest.raises(BagError, match='--namespace rig2'):
        analyze_bag(spaced)
    with pytest.raises(BagError, match=r'no /rig3/msbs/plant/pose messages.*--namespace rig2'):
        analyze_bag(spaced, namespace='rig3')


def test_a_bag_with_a_reset_is_analysed_and_plotted_per_epoch(step_run, tmp_path):
    import subprocess
    import sys

    from msbs_ros.bag.analyze import bag_epochs

    bag, traj, windows = step_run
    reset = bag.with_name('step_run_reset')
    assert bag_epochs(bag) == 1 and bag_epochs(reset) == 2
    expected = step_rmse(traj, windows)
    for epoch in (0, 1, -1):
        got = analyze_bag(reset, epoch=epoch)
        for name, value in expected.items():
            assert got[name] == pytest.approx(value, rel=1e-6), (epoch, name)
    run = subprocess.run([sys.executable, '-m', 'msbs_ros.cli', 'bag', 'analyze', str(reset)], capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0 and 'epoch 0 (before the first reset)' in run.stdout, run
    assert 'epoch 1 (after reset 1)' in run.stdout and run.stdout.count('mm') == 6, run.stdout
    pngs = plot_bag(reset, tmp_path / 'plots')
    assert sorted(p.name for p in pngs) == ['fig14_step_epoch0.png', 'fig14_step_epoch1.png']
