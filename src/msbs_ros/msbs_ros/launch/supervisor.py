"""Start a set of processes, prefix their output with their name, stop them all cleanly.

The launch package does not exist in the PyPI wheels; this is the part of it the graph needs:

- each process runs in its own session (so a terminal's Ctrl-C reaches only the launcher, which then stops the
  children in order with SIGINT -> SIGTERM -> SIGKILL after ``grace`` seconds each), and ends when the launcher
  dies however it dies (:mod:`msbs_ros.process`: SIGTERM from the kernel on the parent's death);
- observers (the recorder) are stopped after everything else has ended: a node leaving hands its last reliable
  messages over while the recorder still takes them (a recorder beside a SCHED_FIFO chain may be seconds behind
  it on a slow machine, and what a publisher had not delivered when it exits is gone);
- every output line is printed as ``[name] line``;
- :meth:`Supervisor.wait` returns when the process named ``until`` exits with 0 (success), when any other
  process exits (failure naming it), on SIGINT/SIGTERM to the launcher, or after ``timeout``.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TextIO

from msbs_ros import process
from msbs_ros.launch.cpu import FIRST_PERIOD, CpuAccount

#: exit codes after which the others stop at once: 2 refused to start, 5 stall (nothing left to react to)
NO_LINGER = (2, 5)
#: s between two samples of the children's CPU time
CPU_SAMPLE = 0.2


@dataclass
class ProcessSpec:
    name: str
    argv: list[str]
    env: dict[str, str] = field(default_factory=dict)  #: added to the launcher's environment
    required: bool = True  #: its death stops the launch (False: e.g. a helper that may end on its own)
    observer: bool = False  #: only listens (the recorder): stopped after the others have ended


@dataclass
class Outcome:
    code: int  #: the launcher's exit code
    reason: str  #: 'done', 'died', 'signal', 'timeout'
    node: str | None = None  #: the process that ended the launch
    node_code: int | None = None
    codes: dict[str, int | None] = field(default_factory=dict)  #: exit code of every process after stop()


class Supervisor:
    def __init__(self, specs: Sequence[ProcessSpec], env: Mapping[str, str] | None = None,
                 out: TextIO | None = None, grace: float = 5.0, linger: float = 0.0) -> None:
        self.specs = list(specs)
        self.env = dict(os.environ if env is None else env)
        self.out = out or sys.stdout
        self.grace = grace
        #: after a node died, keep the others running this long (s) before stopping them, so the safety reaction
        #: (watchdog ramp, touchdown, /diagnostics ERROR) happens and is recorded
        self.linger = linger
        self.procs: dict[str, subprocess.Popen] = {}
        self.tails: dict[str, deque[str]] = {}  #: the last lines each process printed
        self._threads: list[threading.Thread] = []
        self._lock = threading.Lock()
        self._signal: int | None = None
        self.cpu = CpuAccount()  #: the children's CPU at the first period and at the end of the run

    # -- output ---------------------------------------------------------------------------------------------
    def _pump_marks(self, line: str) -> None:
        if FIRST_PERIOD in line:
            self.cpu.mark_start(self.procs)

    def _pump(self, name: str, stream) -> None:
        tail = self.tails.setdefault(name, deque(maxlen=50))
        for line in iter(stream.readline, ''):
            tail.append(line.rstrip())
            self._pump_marks(line)
            self.print(f'[{name}] {line.rstrip()}')
        stream.close()

    def last_error(self, name: str | None) -> str:
        """The last ERROR (or ``error:``) line a process printed, without its logger prefix; '' if none."""
        for line in reversed(self.tails.get(name or '', ())):
            for mark in ('] ERROR] ', '[ERROR] ', 'error: '):
                if mark in line:
                    text = line.split(mark, 1)[1]
                    return text.split(']: ', 1)[1] if text.startswith('[') and ']: ' in text else text
        return ''

    def print(self, line: str) -> None:
        with self._lock:
            print(line, file=self.out, flush=True)

    # -- lifecycle ------------------------------------------------------------------------------------------
    def start(self) -> None:
        for spec in self.specs:
            env = {**self.env, **spec.env, process.ENV: str(os.getpid())}
            proc = subprocess.Popen(spec.argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, text=True, bufsize=1, start_new_session=True)
            self.procs[spec.name] = proc
            thread = threading.Thread(target=self._pump, args=(spec.name, proc.stdout), daemon=True)
            thread.start()
            self._threads.append(thread)
            self.print(f'[launch] started {spec.name} (pid {proc.pid})')

    def _on_signal(self, signum: int, _frame) -> None:
        self._signal = signum

    def wait(self, until: str | None = None, timeout: float | None = None) -> Outcome:
        """Block until the launch ends; see the module docstring."""
        old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)} \
            if threading.current_thread() is threading.main_thread() else {}
        deadline = None if timeout is None else time.monotonic() + timeout
        next_sample = time.monotonic()
        try:
            while True:
                if self._signal is not None:
                    name = signal.Signals(self._signal).name
                    self.print(f'[launch] {name}: stopping every node')
                    return Outcome(128 + self._signal, 'signal')
                for spec in self.specs:
                    rc = self.procs[spec.name].poll()
                    if rc is None:
                        continue
                    if spec.name == until and rc == 0:
                        return Outcome(0, 'done', spec.name, rc)
                    if spec.required or rc != 0:
                        if self.linger > 0 and rc not in NO_LINGER:
                            self.print(f'[launch] node {spec.name} died (exit code {rc}): the others keep running '
                                       f'{self.linger:g} s (safety reaction, recording), then stop')
                            self._sleep_unless_signal(self.linger)
                        self.print(f'[launch] node {spec.name} died (exit code {rc}): stopping the others')
                        return Outcome(1, 'died', spec.name, rc)
                if deadline is not None and time.monotonic() > deadline:
                    return Outcome(0, 'timeout')
                if time.monotonic() >= next_sample:
                    self.cpu.sample(self.procs)
                    next_sample = time.monotonic() + CPU_SAMPLE
                time.sleep(0.05)
        finally:
            for s, handler in old.items():
                signal.signal(s, handler)

    def _sleep_unless_signal(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end and self._signal is None:
            time.sleep(0.02)

    def stop(self) -> dict[str, int | None]:
        """SIGINT every live process, then SIGTERM, then SIGKILL (``grace`` s each), the observers after the
        others; returns exit codes."""
        self.cpu.sample(self.procs)  # the run's end: the shutdown is not the run's cost
        observers = {s.name for s in self.specs if s.observer}
        self._stop([p for n, p in self.procs.items() if n not in observers])
        self._stop([p for n, p in self.procs.items() if n in observers])
        for t in self._threads:
            t.join(timeout=1.0)
        return {name: p.returncode for name, p in self.procs.items()}

    def _stop(self, procs: list[subprocess.Popen]) -> None:
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            alive = [p for p in procs if p.poll() is None]
            if not alive:
                break
            for p in alive:
                try:
                    p.send_signal(signal.SIGCONT)  # a stopped process cannot act on the signal that follows
                    p.send_signal(sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + self.grace
            while time.monotonic() < deadline and any(p.poll() is None for p in alive):
                time.sleep(0.02)
            if sig != signal.SIGINT and any(p.poll() is None for p in alive):
                continue
        for p in procs:
            try:
                p.wait(timeout=self.grace)
            except subprocess.TimeoutExpired:
                pass

    def run(self, until: str | None = None, timeout: float | None = None) -> Outcome:
        self.start()
        try:
            outcome = self.wait(until, timeout)
        finally:
            codes = self.stop()
        outcome.codes = codes
        return outcome
