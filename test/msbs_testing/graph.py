"""Run ``msbs launch`` as a user does, watch the graph from the test process, read the recorded bag.

Every wait here is for an event (a line, a message, a process exit) with a deadline, never a fixed sleep.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections import defaultdict
from pathlib import Path

from msbs_ros import transport

STARTED = re.compile(r'\[launch\] started (\S+) \(pid (\d+)\)')


def ros_env(domain_id: int, **extra: str) -> dict[str, str]:
    """The environment of a process of a test graph: its own domain, discovery on this host only."""
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1',
               **extra)
    env.pop('ROS_LOG_DIR', None)
    return transport.apply(env, transport.process_env(env))


class Launch:
    """``msbs launch ARGS`` in the background; its output collected line by line by a thread.

    ``cwd``: working directory (with ``HOME`` under it, so nothing lands in the real home).  Every node process is
    known by the PID the launcher prints, and :meth:`close` kills whatever is left of them.
    """

    def __init__(self, *args: str, domain_id: int, cwd: Path | None = None, env: dict | None = None,
                 prefix: tuple[str, ...] = (), preflight: bool = False) -> None:
        """``prefix``: the command the launcher runs under (e.g. ``ip netns exec NS``, which execs it).
        ``preflight``: a realtime launch may be refused by the plant's preflight (exit 2); by default the tests run
        realtime with ``--force``, so a loaded machine's first second does not stop a test of something else."""
        args = tuple(args)
        realtime = any(a == '--mode' and b == 'realtime' for a, b in zip(args, args[1:]))
        if realtime and not preflight and '--force' not in args:
            args = (*args, '--force')
        extra = {}
        if cwd is not None:
            cwd = Path(cwd)
            (cwd / 'home').mkdir(parents=True, exist_ok=True)
            extra['HOME'] = str(cwd / 'home')
        self.cwd = cwd
        self.t0 = time.time()
        argv = [*prefix, sys.executable, '-m', 'msbs_ros.cli', 'launch', '--domain-id', str(domain_id), *args]
        self.proc = subprocess.Popen(argv, env={**ros_env(domain_id, **extra), **(env or {})}, cwd=cwd,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line.rstrip('\n'))

    def wait_for(self, pattern: str, timeout: float, start: int = 0) -> float | None:
        """Wall time (time.time()) when a line matching ``pattern`` was first seen, or None (timeout or exit);
        ``start``: look only at lines from this index on (``len(launch.lines)`` before an action: its effect)."""
        deadline = time.monotonic() + timeout
        seen = start
        while time.monotonic() < deadline:
            lines = self.lines[:]
            for line in lines[seen:]:
                if re.search(pattern, line):
                    return time.time()
            seen = len(lines)
            if self.proc.poll() is not None:
                self._reader.join(timeout=5)
                if len(self.lines) == seen:
                    return None
                continue
            time.sleep(0.02)
        return None

    def read_until(self, pattern: str, timeout: float) -> bool:
        return self.wait_for(pattern, timeout) is not None

    def pids(self) -> dict[str, int]:
        return {m.group(1): int(m.group(2)) for line in list(self.lines) if (m := STARTED.search(line))}

    children = pids

    def signal(self, node: str, sig: int) -> float:
        os.kill(self.pids()[node], sig)
        return time.time()

    def wait(self, timeout: float) -> tuple[int, str]:
        """(exit code, whole output) once the launcher has ended; AssertionError naming the tail if it does not."""
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.close()
            raise AssertionError('launch did not end in time:\n' + self.text()[-4000:]) from None
        self._reader.join(timeout=5)
        return self.proc.returncode, self.text()

    def text(self) -> str:
        return '\n'.join(self.lines)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        for pid in self.pids().values():
            for sig in (signal.SIGCONT, signal.SIGKILL):
                try:
                    os.kill(pid, sig)
                except ProcessLookupError:
                    break

    def __enter__(self) -> Launch:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


#: the start of a realtime preflight's refusal (nodes/preflight.py), after the refusing node's name
PREFLIGHT_REFUSAL = (r"realtime preflight: this machine cannot hold the rig's deadlines now: round trip "
                     r'p50 [0-9.]+ ms, p99 [0-9.]+ ms; ')


def preflight_refusal(out: str, node: str, budget: str = r'[^)]*') -> str:
    """The launch output's one last line, checked to be ``node``'s preflight refusal with the figures and the
    options (``budget``: a regex of the parenthesised budget, e.g. '1 period of 1 ms'); AssertionError if not."""
    last = [ln for ln in out.splitlines() if ln.startswith('msbs launch:')]
    assert len(last) == 1 and re.search(rf'msbs launch: error: {node}: {PREFLIGHT_REFUSAL}budget [0-9.]+ ms '
                                        rf'\({budget}\).*--force', last[0]), out[-3000:]
    return last[0]


def first_departure(result) -> float | None:
    """t (s) from which a realtime result may part from lockstep, by the nodes' own account: the plant's first
    deadline miss or the first period a chain node skipped (its /diagnostics in the result), None if neither."""
    import json

    found = []
    for name, health in json.loads(str(result['diagnostics'])).items():
        for key in ('first deadline miss at t [s]', 'first skipped period at t [s]'):
            value = health.get(key, 'none') if name.startswith(('plant', 'rig')) or 'skipped' in key else 'none'
            if value != 'none':
                found.append(float(value))
    return min(found) if found else None


def alive(pid: int) -> bool:
    """The process exists and is not a zombie."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        return Path(f'/proc/{pid}/stat').read_text().split()[2] != 'Z'
    except OSError:
        return False


def wait_until(predicate, timeout: float, interval: float = 0.02) -> bool:
    """Poll ``predicate()`` until it is true (True) or ``timeout`` s have passed (False)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return bool(predicate())


def read_bag(path: Path) -> dict[str, list[tuple[int, object]]]:
    """topic -> [(receive time ns, message)] of a recorded bag (rosbags AnyReader, Jazzy types)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out: dict[str, list] = defaultdict(list)
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, t, raw in reader.messages():
            out[conn.topic].append((t, reader.deserialize(raw, conn.msgtype)))
    return out


def statuses(bag, name_prefix: str) -> list[tuple[int, object]]:
    """(t, DiagnosticStatus) of /diagnostics whose name starts with ``name_prefix``."""
    return [(t, s) for t, m in bag.get('/diagnostics', []) for s in m.status if s.name.startswith(name_prefix)]


def values(status) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def files_under(root: Path) -> list[Path]:
    return sorted(p for p in Path(root).rglob('*') if p.is_file())


class Probe:
    """An rclpy node in the test process on its own context (domain ``domain_id``), spun by a thread."""

    def __init__(self, domain_id: int, subscriptions=()) -> None:
        """``subscriptions``: (message class, topic, QoS) created before the spin thread starts."""
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.rclpy = rclpy
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = rclpy.create_node('probe', context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.received: dict[str, list[tuple[float, object]]] = defaultdict(list)
        for msg_type, topic, profile in subscriptions:
            self.subscribe(msg_type, topic, profile)
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop and self.ctx.ok():
            try:
                self.ex.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - shutting down
                if self._stop:
                    return

    def subscribe(self, msg_type, topic: str, qos) -> None:
        self.node.create_subscription(msg_type, topic, lambda m, t=topic: self.received[t].append((time.time(), m)),
                                      qos)

    def wait_for(self, topic: str, count: int, timeout: float) -> bool:
        """Until ``count`` messages on ``topic`` have arrived (True) or ``timeout`` (False)."""
        return wait_until(lambda: len(self.received[topic]) >= count, timeout)

    def close(self) -> None:
        self._stop = True
        self._thread.join(timeout=2)
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.ctx)
