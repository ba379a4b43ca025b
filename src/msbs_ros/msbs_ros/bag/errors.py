"""Errors of the bag tools: one line naming the file and the problem; the CLI turns them into exit code 2."""
from __future__ import annotations

from pathlib import Path

from msbs_core.errors import MsbsError

__all__ = ['BagError']


class BagError(MsbsError):
    """A bag (or a path given as one) cannot be used: ``str(err)`` is ``<file>: <problem>``."""

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path, self.problem = str(path), problem
        super().__init__(f'{self.path}: {problem}')
