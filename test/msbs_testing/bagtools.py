"""Helpers of the bag tests: the ``msbs`` CLI in a subprocess or in-process, stopping it, reading bags raw."""
from __future__ import annotations

import io
import subprocess
import sys
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

from msbs_testing.graph import ros_env

TALKER = Path(__file__).resolve().parent / 'talker.py'


def typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def msbs(*args: str, cwd: Path, domain: int, **kw) -> subprocess.Popen:
    """``msbs ARGS`` as a subprocess on ``domain`` (stdout and stderr piped, text)."""
    return subprocess.Popen([sys.executable, '-m', 'msbs_ros.cli', *args], cwd=cwd, env=ros_env(domain),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def stop(proc: subprocess.Popen, sig: int, timeout: float = 15.0) -> tuple[int, str]:
    """Send ``sig`` (if still running) and collect (exit code, stderr); AssertionError if it does not end."""
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
        raise AssertionError(f'process {proc.args} did not stop on signal {sig}: {err}') from None
    return proc.returncode, err


def read_raw(bag: Path) -> dict[str, list[tuple[int, bytes, str]]]:
    """topic -> [(log time ns, CDR bytes, type)] with rosbags' AnyReader."""
    from rosbags.highlevel import AnyReader

    out: dict[str, list] = {}
    with AnyReader([bag], default_typestore=typestore()) as reader:
        for conn, ts, data in reader.messages():
            out.setdefault(conn.topic, []).append((ts, bytes(data), conn.msgtype))
    return out


def snapshot(path: Path) -> dict[str, tuple[str, int]]:
    """sha256 and mtime of every file under ``path`` (to show an input was not modified)."""
    import hashlib

    files = [path] if path.is_file() else sorted(p for p in path.rglob('*') if p.is_file())
    return {str(p): (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime_ns) for p in files}


def run_cli(*args: str) -> tuple[int, str, str]:
    """``msbs ARGS`` in this process: (exit code, stdout, stderr)."""
    from msbs_ros.cli import main

    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(list(args))
    return code, out.getvalue(), err.getvalue()
