"""A launched process ends when its launcher dies, however the launcher dies (SIGKILL included).

The launcher puts its PID in ``MSBS_LAUNCHER_PID``; the child asks the kernel for SIGTERM when its parent dies
(``prctl(PR_SET_PDEATHSIG)``, Linux) and, for the window before that call and for other kernels,
:func:`launcher_gone` tells its spin loop that the parent is no longer the launcher.
"""
from __future__ import annotations

import ctypes
import os
import signal

ENV = 'MSBS_LAUNCHER_PID'
_PR_SET_PDEATHSIG = 1


def _launcher_pid() -> int | None:
    value = os.environ.get(ENV, '')
    return int(value) if value.isdigit() else None


def tie_to_launcher() -> None:
    """SIGTERM to this process when its parent dies (no-op when not started by a launcher)."""
    pid = _launcher_pid()
    if pid is None:
        return
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    except (OSError, AttributeError):
        pass  # not Linux: launcher_gone() still ends the spin loop
    if os.getppid() != pid:  # the launcher died before the call above
        os.kill(os.getpid(), signal.SIGTERM)


def launcher_gone() -> bool:
    """True when this process was started by a launcher that is no longer its parent."""
    pid = _launcher_pid()
    return pid is not None and os.getppid() != pid


PRIORITY_ENV = 'MSBS_REALTIME_PRIORITY'


def take_priority() -> None:
    """SCHED_FIFO at ``$MSBS_REALTIME_PRIORITY`` for this process before it starts any thread (threads inherit
    it): the launcher's recorder keeps up with a realtime chain that runs under SCHED_FIFO itself."""
    value = os.environ.get(PRIORITY_ENV, '')
    if value.isdigit() and int(value) > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(value)))
        except (OSError, AttributeError) as exc:
            print(f'realtime priority {value} refused: {exc}', flush=True)
