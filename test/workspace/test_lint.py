"""The linter passes on the whole repository (settings in test/ruff.toml)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_ruff_is_clean():
    ruff = Path(sys.executable).parent / 'ruff'
    run = subprocess.run([str(ruff), 'check', '--config', str(ROOT / 'test' / 'ruff.toml'), '--output-format',
                          'concise', 'src', 'test'], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr


def test_core_has_no_ros_imports():
    """The physics and control core knows nothing of ROS (the layout's first rule)."""
    offenders = []
    for path in (ROOT / 'src' / 'msbs_core').rglob('*.py'):
        for no, line in enumerate(path.read_text().splitlines(), 1):
            stripped = line.strip()
            if stripped.startswith(('import ', 'from ')) and any(
                    mod in stripped.split()[1] for mod in ('rclpy', 'rosbags', '_msgs', 'msbs_ros')):
                offenders.append(f'{path.relative_to(ROOT)}:{no}: {stripped}')
    assert not offenders, '\n'.join(offenders)
