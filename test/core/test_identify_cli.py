"""`msbs identify` fits Table 3, writes a rig file that reproduces it, and never overwrites."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
from msbs_core.rig import load_rig
from msbs_core.rig.paper import load_table3

EXE = Path(sys.executable).parent / 'msbs'


def test_identify_writes_a_rig_that_reproduces_table3(tmp_path):
    out = tmp_path / 'fitted.yaml'
    run = subprocess.run([str(EXE), 'identify', '-o', str(out)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    rig = load_rig(out)
    assert abs(rig.equilibrium[2] + 0.040) < 0.5e-3
    computed, published = rig.derivative_table().paper, load_table3().paper
    nonzero = published != 0
    rel = np.abs(computed[nonzero] / published[nonzero] - 1)
    assert rel.max() < 0.02
    assert np.abs(computed[~nonzero]).max() < 0.01
    again = subprocess.run([str(EXE), 'identify', '-o', str(out)], capture_output=True, text=True, timeout=300)
    assert again.returncode == 2 and 'not overwriting' in again.stderr
