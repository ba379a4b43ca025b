"""What a process of the graph is, below every package folder: its tie to the launcher, its priority, its CPU
wake-up latency hold, and the exit codes.

``launch/`` (the launcher, the recorder process, the peer watch), ``nodes/`` and ``hardware/`` import these; this
module imports nothing of theirs.  The state here (threads already under SCHED_FIFO, the held latency request) is
per process by nature: both live exactly as long as the process.

Tie to the launcher: the launcher puts its PID in ``MSBS_LAUNCHER_PID``; the child asks the kernel for SIGTERM
when its parent dies (``prctl(PR_SET_PDEATHSIG)``, Linux) and, for the window before that call and for other
kernels, :func:`launcher_gone` tells its spin loop that the parent is no longer the launcher.
"""
from __future__ import annotations

import ctypes
import os
import signal
import struct

#: exit codes of a node (and of ``msbs launch``): see the README
EXIT_OK, EXIT_DIED, EXIT_REFUSED, EXIT_START, EXIT_MODEL_LOST, EXIT_STALL = 0, 1, 2, 3, 4, 5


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


_PRIORITISED: set[int] = set()  #: threads of this process already under SCHED_FIFO

#: the kernel's PM QoS request for CPU wake-up latency: while a process holds it open with 0 written, no idle CPU
#: goes deeper than polling (what cyclictest does): a halted vCPU wakes slowly and with cold caches (figures in
#: the nodes README).  The price: idle CPUs spin.
CPU_LATENCY_DEVICE = '/dev/cpu_dma_latency'
_CPU_LATENCY: list[int] = []  #: the held file descriptor (released when the process ends)


def hold_cpu_latency() -> str | None:
    """Ask the kernel for 0 us CPU wake-up latency for as long as this process lives; None or why not."""
    if _CPU_LATENCY:
        return None
    try:
        fd = os.open(CPU_LATENCY_DEVICE, os.O_WRONLY)
        try:
            os.write(fd, struct.pack('i', 0))
        except OSError:
            os.close(fd)
            raise
    except OSError as exc:
        return f'{CPU_LATENCY_DEVICE}: {exc.strerror}: idle CPUs may sleep deeply (slower wake-ups)'
    _CPU_LATENCY.append(fd)
    return None


def set_realtime_priority(priority: int) -> str | None:
    """Every thread of this process to SCHED_FIFO at ``priority``; returns None or the reason it failed.

    Called again after start and then with every /diagnostics report: the middleware starts threads of its own
    (shared-memory listeners) as endpoints match, and a normal-priority listener would delay the chain.
    """
    try:
        for tid in (int(t) for t in os.listdir('/proc/self/task')):
            if tid not in _PRIORITISED:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
                _PRIORITISED.add(tid)
    except (OSError, AttributeError) as exc:
        return f'SCHED_FIFO {priority} refused: {exc}'
    return None


def make_executor(context=None):
    """The executor of every process of the graph: rclpy's EventsExecutor (driven with ``spin_once`` in a loop:
    its ``spin()`` does not return on this machine, ENVIRONMENT.md)."""
    from rclpy.experimental import EventsExecutor
    return EventsExecutor(context=context)
