"""A ROS user's `colcon build` of the two packages works and gives runnable executables in lib/<package>."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
COLCON = Path(sys.executable).parent / 'colcon'


@pytest.mark.skipif(not COLCON.exists(), reason='colcon is not installed in this environment (msbs_ros[test])')
@pytest.mark.timeout(600)
def test_colcon_build_installs_ros_style_executables(tmp_path, domain_id):
    ws = tmp_path / 'ws'
    shutil.copytree(ROOT / 'src', ws / 'src', ignore=shutil.ignore_patterns('*.egg-info', '__pycache__'))
    shutil.copytree(ROOT / 'config', ws / 'config')
    shutil.copy(ROOT / 'colcon.meta', ws / 'colcon.meta')
    env = {k: v for k, v in os.environ.items() if not k.startswith('COLCON')}
    build = subprocess.run([str(COLCON), 'build', '--base-paths', 'src'], cwd=ws, env=env, capture_output=True,
                           text=True, timeout=300)
    assert build.returncode == 0, build.stdout + build.stderr
    lib = ws / 'install' / 'msbs_ros' / 'lib' / 'msbs_ros'
    for exe in ('msbs', 'msbs_plant', 'msbs_laser_sensor', 'msbs_controller', 'msbs_amplifier',
                'msbs_experiment_driver'):
        assert (lib / exe).is_file(), f'{exe} missing from {lib}'
    assert (ws / 'install' / 'msbs_core' / 'share' / 'msbs_core' / 'config' / 'paper_rig.yaml').is_file()
    # run the installed executable the way `ros2 run` would, after sourcing the workspace
    script = f'. {ws / "install" / "setup.sh"} && {lib / "msbs"} model --json'
    run = subprocess.run(['sh', '-c', script], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert '"equilibrium"' in run.stdout
    # the shipped parameter files and the Foxglove layout are installed, and an installed launch uses them
    share = ws / 'install' / 'msbs_ros' / 'share' / 'msbs_ros' / 'config'
    shipped = sorted(p.name for p in (ROOT / 'config' / 'params').glob('*.yaml'))
    assert sorted(p.name for p in (share / 'params').glob('*.yaml')) == shipped
    assert (share / 'foxglove' / 'msbs.json').is_file()
    launch = (f'. {ws / "install" / "setup.sh"} && {lib / "msbs"} launch --mode lockstep --experiment hold '
              f'--duration 0.3 --no-scene --domain-id {domain_id}')
    run = subprocess.run(['sh', '-c', launch], cwd=tmp_path, env={**env, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'},
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    assert f'shipped parameters from {share / "params"}' in run.stdout, run.stdout[:2000]
