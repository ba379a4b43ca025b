"""Named errors of the core. Messages say what was wrong, where, and what was expected."""
from __future__ import annotations


class MsbsError(Exception):
    """Base class of every error the core raises on purpose."""


class ConfigError(MsbsError):
    """A configuration file is missing, unreadable, or a key in it is wrong.

    ``str(err)`` is one line: ``<file>: <key>: <problem>; expected <what>``.
    """

    def __init__(self, file: str, key: str, problem: str, expected: str | None = None) -> None:
        self.file, self.key, self.problem, self.expected = str(file), key, problem, expected
        text = f'{self.file}: {key}: {problem}' if key else f'{self.file}: {problem}'
        if expected:
            text += f'; expected {expected}'
        super().__init__(text)


class InputError(MsbsError, ValueError):
    """A run-time input (setpoint, load, gain, message) is not acceptable."""


class UncontrollableRigError(MsbsError, ValueError):
    """The coil currents cannot produce some wrench direction; the message names the missing DOF."""


class UnstableDesignError(MsbsError, ValueError):
    """Controller gains that would make the loop unstable; the message names the failing margin."""
