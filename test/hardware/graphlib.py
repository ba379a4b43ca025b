"""Run ``msbs launch`` as a user does, watch the graph from the test process, read the recorded bag."""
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

STARTED = re.compile(r'\[launch\] started (\S+) \(pid (\d+)\)')


class Launch:
    """``msbs launch ARGS`` in ``cwd`` with ``HOME`` under it; output collected by a thread; children by PID."""

    def __init__(self, *args: str, domain_id: int, cwd: Path) -> None:
        self.cwd = Path(cwd)
        (self.cwd / 'home').mkdir(parents=True, exist_ok=True)
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                   PYTHONUNBUFFERED='1', HOME=str(self.cwd / 'home'))
        env.pop('ROS_LOG_DIR', None)
        self.t0 = time.time()
        self.proc = subprocess.Popen([sys.executable, '-m', 'msbs_ros.cli', 'launch', '--domain-id', str(domain_id),
                                      *args], env=env, cwd=self.cwd, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True)
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line.rstrip('\n'))

    def wait_for(self, pattern: str, timeout: float) -> float | None:
        """Wall time (time.time()) the first line matching ``pattern`` was seen, or None."""
        deadline = time.monotonic() + timeout
        seen = 0
        while time.monotonic() < deadline:
            for line in self.lines[seen:]:
                if re.search(pattern, line):
                    return time.time()
            seen = len(self.lines)
            if self.proc.poll() is not None and seen == len(self.lines):
                return None
            time.sleep(0.02)
        return None

    def pids(self) -> dict[str, int]:
        return {m.group(1): int(m.group(2)) for line in list(self.lines) if (m := STARTED.search(line))}

    def signal(self, node: str, sig: int) -> float:
        os.kill(self.pids()[node], sig)
        return time.time()

    def wait(self, timeout: float) -> tuple[int, str]:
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


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is not alive
        return Path(f'/proc/{pid}/stat').read_text().split()[2] != 'Z'
    except OSError:
        return False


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

    def close(self) -> None:
        self._stop = True
        self._thread.join(timeout=2)
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.ctx)
