"""Start `msbs launch` / `msbs run` the way a user does (separate processes) and clean up every process by PID."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

STARTED = re.compile(r'\[launch\] started (\S+) \(pid (\d+)\)')


def ros_env(domain_id: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    return env


class Launch:
    """``msbs launch ...`` in the background; ``wait()`` -> (exit code, output); children killed at ``close``."""

    def __init__(self, *args: str, domain_id: int) -> None:
        self.proc = subprocess.Popen([sys.executable, '-m', 'msbs_ros.cli', 'launch', '--domain-id',
                                      str(domain_id), *args], env=ros_env(domain_id), stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True)
        self.lines: list[str] = []

    def read_until(self, pattern: str, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        fd = self.proc.stdout.fileno()
        os.set_blocking(fd, False)
        buf = ''
        try:
            while time.monotonic() < deadline:
                try:
                    chunk = os.read(fd, 65536).decode(errors='replace')
                except BlockingIOError:
                    chunk = ''
                if chunk:
                    buf += chunk
                    *done, buf = buf.split('\n')
                    self.lines += done
                    if any(re.search(pattern, line) for line in done):
                        return True
                elif self.proc.poll() is not None:
                    return False
                else:
                    time.sleep(0.05)
            return False
        finally:
            os.set_blocking(fd, True)
            if buf:
                self.lines.append(buf)

    def children(self) -> dict[str, int]:
        return {m.group(1): int(m.group(2)) for line in self.lines if (m := STARTED.search(line))}

    def wait(self, timeout: float) -> tuple[int, str]:
        try:
            out, _ = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.send_signal(signal.SIGTERM)
            out, _ = self.proc.communicate(timeout=30)
            self.lines += out.splitlines()
            raise AssertionError('launch did not end in time:\n' + '\n'.join(self.lines[-60:])) from None
        self.lines += out.splitlines()
        return self.proc.returncode, '\n'.join(self.lines)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        for pid in self.children().values():
            if alive(pid):
                os.kill(pid, signal.SIGKILL)


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is not alive
        with open(f'/proc/{pid}/stat') as f:
            return f.read().split()[2] != 'Z'
    except OSError:
        return False
