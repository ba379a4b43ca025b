"""Where the shipped configuration lives, for a pip -e install, a colcon install, or an override."""
from __future__ import annotations

import os
import sys
from pathlib import Path


def config_dir() -> Path:
    """The folder holding the shipped rig and run configuration.

    Order: ``$MSBS_CONFIG_DIR``; the repository's ``config/`` (editable install: this file is
    ``<repo>/src/msbs_core/msbs_core/paths.py``); ``<prefix>/share/msbs_core/config`` (colcon / wheel install).
    """
    env = os.environ.get('MSBS_CONFIG_DIR')
    if env:
        return Path(env)
    repo = Path(__file__).resolve().parents[3] / 'config'
    if repo.is_dir():
        return repo
    for prefix in (sys.prefix, *os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)):
        share = Path(prefix) / 'share' / 'msbs_core' / 'config'
        if prefix and share.is_dir():
            return share
    return repo


def repo_root() -> Path | None:
    """The repository root for an editable install, else None."""
    root = Path(__file__).resolve().parents[3]
    return root if (root / 'config').is_dir() and (root / 'src').is_dir() else None


def default_rig_file() -> Path:
    """The shipped, identified paper rig."""
    return config_dir() / 'paper_rig.yaml'
