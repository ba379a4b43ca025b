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
