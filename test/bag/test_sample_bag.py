"""The shipped sample bag is a complete step run whose analysis gives the numbers `msbs sim step` gives."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from msbs_ros.bag.analyze import analyze_bag

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / 'bags' / 'sample_step'


@pytest.mark.slow
def test_sample_bag_reproduces_the_in_process_step_rmse():
    bag_rmse = analyze_bag(SAMPLE)
    exe = Path(sys.executable).parent / 'msbs'
    run = subprocess.run([str(exe), 'sim', 'step', '--json', '--seed', '0'], capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stderr
    sim_rmse = json.loads(run.stdout)['rmse']
    assert set(bag_rmse) == {'x', 'y', 'z', 'roll', 'pitch', 'yaw'}
    for k, v in sim_rmse.items():
        np.testing.assert_allclose(bag_rmse[k], v, rtol=1e-3, err_msg=k)


def test_sample_bag_is_small_and_has_metadata():
    size = sum(p.stat().st_size for p in SAMPLE.iterdir())
    assert size < 5 * 2**20
    assert (SAMPLE / 'metadata.yaml').is_file()


def test_the_sample_bags_embedded_record_names_its_own_files():
    """rosbag2 embeds its metadata in each MCAP file (a 'rosbag2' metadata record): the file names there are the
    bag's (the sample bag was once renamed after recording and named 'sample_step.new_0.mcap')."""
    import yaml
    from mcap.reader import make_reader

    listed = yaml.safe_load((SAMPLE / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    on_disk = sorted(p.name for p in SAMPLE.glob('*.mcap'))
    assert sorted(listed['relative_file_paths']) == on_disk
    for name in on_disk:
        with open(SAMPLE / name, 'rb') as f:
            records = [m for m in make_reader(f).iter_metadata() if m.name == 'rosbag2']
        assert records, f'{name}: no rosbag2 metadata record'
        embedded = yaml.safe_load(records[-1].metadata['serialized_metadata'])
        assert sorted(embedded['relative_file_paths']) == on_disk, (name, embedded['relative_file_paths'])
        assert sorted(f['path'] for f in embedded['files']) == on_disk, name
