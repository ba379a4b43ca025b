"""A disk that fills while recording: the recorder ends with one line, and the bag, copied to a disk with room,
is recovered by reindex (which, on the full disk itself, says so in one line and leaves the bag as it was).
The full disk is a small tmpfs (needs root, as on the project machine and CI)."""
from __future__ import annotations

import shutil
import subprocess
import sys

import pytest
from msbs_ros.bag.reindex import reindex
from msbs_testing.bagtools import TALKER, msbs, read_raw, run_cli, snapshot
from msbs_testing.graph import ros_env
from msbs_testing.talker import make
from rclpy.serialization import deserialize_message


@pytest.fixture
def small_disk(tmp_path):
    disk = tmp_path / 'disk'
    disk.mkdir()
    done = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=400k', 'tmpfs', str(disk)], capture_output=True,
                          check=False)
    if done.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here: {done.stderr.decode().strip()}')
    try:
        yield disk
    finally:
        subprocess.run(['umount', '-l', str(disk)], check=False)


def test_full_disk_ends_the_recorder_with_one_line_and_reindex_recovers_a_copy(small_disk, tmp_path, domain_id):
    rec = msbs('bag', 'record', '--topics', '/t/pose', '/t/joint', '/t/str', '-o', str(small_disk / 'bag'),
               cwd=tmp_path, domain=domain_id)
    talker = subprocess.Popen([sys.executable, str(TALKER), '--count', '4000', '--rate', '1000', '--late-subs', '0',
                               '--late-count', '0'], env=ros_env(domain_id), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
    try:
        _, err = rec.communicate(timeout=90)
    finally:
        for p in (rec, talker):
            if p.poll() is None:
                p.kill()
            p.communicate()
    assert rec.returncode == 1, err
    lines = [line for line in err.strip().splitlines() if not line.startswith('[msbs bag record]')]
    assert len(lines) == 1 and 'disk full' in lines[0] and 'reindex' in lines[0], err
    assert 'Traceback' not in err
    # reindex in place on the full disk: one line, the bag untouched, no temporary file left
    before = snapshot(small_disk / 'bag')
    code, _, rerr = run_cli('bag', 'reindex', str(small_disk / 'bag'))
    assert code == 2 and 'no space left' in rerr and len(rerr.strip().splitlines()) == 1, rerr
    assert snapshot(small_disk / 'bag') == before
    copy = tmp_path / 'copy'
    shutil.copytree(small_disk / 'bag', copy)
    report = reindex(copy)
    assert 'recovered' in str(report)
    raw = read_raw(copy)
    assert sum(len(v) for v in raw.values()) > 100
    for topic, got in raw.items():  # a clean prefix of what was sent
        cls = type(make(topic, 0))
        assert all(deserialize_message(d, cls) == make(topic, i) for i, (_, d, _) in enumerate(got)), topic
