"""Command-line values checked before anything starts: argparse ``type=`` functions and output-path checks.

Each ``type=`` function raises ``argparse.ArgumentTypeError`` (argparse turns it into one line and exit 2); the
path checks raise :class:`~msbs_core.errors.InputError`.  Numbers are finite and bounded, seeds fit every
consumer (the ROS nodes declare them in [0, 2**31 - 1]), and an output is checked for a writable folder first.
"""
from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable
from pathlib import Path

from msbs_core.errors import InputError
from msbs_core.sim.run_config import MAX_DURATION

SEED_MAX = 2**31 - 1  #: largest seed (the nodes' `seed` parameter range)
#: the severities rcl accepts after --log-level (checked against rclpy.init: 'warning' is refused), lower case
LOG_LEVELS = ('debug', 'info', 'warn', 'error', 'fatal', 'unset')
PLOT_SUFFIXES = ('.png', '.pdf', '.svg')


def _short(text: str) -> str:
    return repr(text) if len(text) <= 40 else repr(text[:37] + '...')


def number(low: float, high: float, unit: str = '', *, open_low: bool = False) -> Callable[[str], float]:
    """A finite float in [low, high] (or (low, high] with ``open_low``)."""
    span = f'{"(" if open_low else "["}{low:g}, {high:g}]' + (f' {unit}' if unit else '')

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'{_short(text)} is not a number; expected one in {span}') from None
        if not math.isfinite(value) or value < low or value > high or (open_low and value == low):
            raise argparse.ArgumentTypeError(f'{_short(text)} is out of range; expected a number in {span}')
        return value
    parse.__name__ = 'number'
    return parse


def integer(low: int, high: int) -> Callable[[str], int]:
    """An integer in [low, high] (decimal)."""
    def parse(text: str) -> int:
        try:
            value = int(text) if len(text) <= 30 else None
        except ValueError:
            value = None
        if value is None or not low <= value <= high:
            raise argparse.ArgumentTypeError(f'{_short(text)} is not an integer in [{low}, {high}]')
        return value
    parse.__name__ = 'integer'
    return parse


#: a run length: finite, > 0 and at most MAX_DURATION s
duration = number(0.0, MAX_DURATION, 's', open_low=True)
duration.__name__ = 'duration'
seed = integer(0, SEED_MAX)
seed.__name__ = 'seed'


def log_level(text: str) -> str:
    """A log level of rcutils (case-insensitive)."""
    if text.lower() not in LOG_LEVELS:
        raise argparse.ArgumentTypeError(f'{_short(text)} is not a log level; expected one of '
                                         f'{", ".join(LOG_LEVELS)}')
    return text.lower()


def writable_folder(path: Path, option: str) -> None:
    """The folder that will hold ``path`` exists (or can be made under an existing one) and is writable."""
    parent = path.parent if str(path.parent) else Path('.')
    existing = parent
    while not existing.exists():
        if existing.is_symlink():
            raise InputError(f'{option} {path}: {existing} is a dangling symlink')
        if existing == existing.parent:
            break
        existing = existing.parent
    if not existing.is_dir():
        raise InputError(f'{option} {path}: {existing} is not a folder')
    if not os.access(existing, os.W_OK | os.X_OK) or os.statvfs(existing).f_flag & os.ST_RDONLY:
        raise InputError(f'{option} {path}: folder {existing} is not writable')


def new_output(path: str | Path, option: str, make_parents: bool = False) -> Path:
    """An output path that must not exist yet (a bag folder, a written rig file) in a writable folder.

    ``make_parents``: the writer creates missing folders (a bag recorder), so an existing writable ancestor will do.
    """
    p = Path(path)
    if not str(path):
        raise InputError(f'{option}: empty path')
    if p.exists() or p.is_symlink():
        raise InputError(f'{option} {p}: exists already, not overwriting; expected a new path')
    parent = p.parent if str(p.parent) else Path('.')
    if not make_parents and not parent.is_dir():
        raise InputError(f'{option} {p}: folder {parent} does not exist')
    writable_folder(p, option)
    return p


def output_file(path: str | Path, option: str, suffixes: tuple[str, ...], default_suffix: str | None = None) -> Path:
    """A file to (over)write: not a folder, in an existing writable folder, with one of ``suffixes``.

    With ``default_suffix``, a name without a suffix gets it (so the message can name the file really written).
    """
    p = Path(path)
    if not str(path):
        raise InputError(f'{option}: empty path')
    if p.is_dir():
        raise InputError(f'{option} {p}: is a folder; expected a file name')
    if p.suffix.lower() not in suffixes:
        if p.suffix or default_suffix is None:
            raise InputError(f'{option} {p}: unknown file type {p.suffix!r}; expected one of {", ".join(suffixes)}')
        p = p.with_name(p.name + default_suffix)
    if p.is_dir():
        raise InputError(f'{option} {p}: is a folder; expected a file name')
    if p.exists() and not os.access(p, os.W_OK):
        raise InputError(f'{option} {p}: exists and is not writable')
    parent = p.parent if str(p.parent) else Path('.')
    if not parent.is_dir():
        raise InputError(f'{option} {p}: folder {parent} does not exist')
    writable_folder(p, option)
    return p
