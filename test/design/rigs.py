"""The test rigs of this folder (6, 10 and 12 coils; written by hand-checked geometry, see each file's header)."""
from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).parent
RIGS = {6: HERE / 'rig6.yaml', 10: HERE / 'rig10.yaml', 12: HERE / 'rig12.yaml'}
