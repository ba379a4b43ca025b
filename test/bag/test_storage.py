"""BagWriter without ROS: splitting, metadata layout, never overwriting, flush-then-crash recovery, filters."""
from __future__ import annotations

import os
from datetime import datetime
from pathlib import Path

import pytest
from msbs_ros.bag.errors import BagError
from msbs_ros.bag.recorder import TopicFilter, default_output
from msbs_ros.bag.reindex import reindex
from msbs_ros.bag.storage import BagWriter
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from ruamel.yaml import YAML

TS = get_typestore(Stores.ROS2_JAZZY)
STRING = 'std_msgs/msg/String'


def write_bag(path: Path, storage: str, n: int = 100, **kw) -> BagWriter:
    writer = BagWriter(path, storage, **kw).open()
    msgdef, _ = TS.generate_msgdef(STRING, ros_version=2)
    handle = writer.add_topic('/s', STRING, msgdef, TS.hash_rihs01(STRING))
    for i in range(n):
        writer.write(handle, 1_000_000_000 + i * 10_000_000, TS.serialize_cdr(TS.types[STRING](data=f'm{i}'), STRING))
    return writer


def read_strings(bag: Path) -> list[str]:
    with AnyReader([bag], default_typestore=TS) as reader:
        return [reader.deserialize(d, c.msgtype).data for c, _, d in reader.messages()]


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_split_by_duration(tmp_path, storage):
    bag = tmp_path / 'b'
    write_bag(bag, storage, 100, max_duration_ns=250_000_000).close()  # 10 ms apart: 26 messages per file
    meta = YAML(typ='safe').load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    ext = '.mcap' if storage == 'mcap' else '.db3'
    assert meta['relative_file_paths'] == [f'b_{i}{ext}' for i in range(4)]
    assert [f['message_count'] for f in meta['files']] == [26, 26, 26, 22]
    assert meta['message_count'] == 100 and meta['duration']['nanoseconds'] == 990_000_000
    assert meta['version'] == 9 and meta['storage_identifier'] == storage and meta['ros_distro'] == 'jazzy'
    assert list(meta) == ['version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
                          'topics_with_message_count', 'compression_format', 'compression_mode',
                          'relative_file_paths', 'files', 'custom_data', 'ros_distro']
    assert read_strings(bag) == [f'm{i}' for i in range(100)]


def test_split_by_size(tmp_path):
    bag = tmp_path / 'b'
    write_bag(bag, 'mcap', 200, max_size=2000).close()
    files = sorted(bag.glob('*.mcap'))
    assert len(files) > 2
    assert read_strings(bag) == [f'm{i}' for i in range(200)]


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_never_overwrites(tmp_path, storage):
    (tmp_path / 'b').mkdir()
    with pytest.raises(BagError, match='exists already'):
        BagWriter(tmp_path / 'b', storage).open()


CRASH = """
import os, signal, sys
from bag.test_storage import TS, STRING, write_bag
writer = write_bag({bag!r}, {storage!r}, 50, max_duration_ns=200_000_000)  # 3 files
writer.flush()
for i in range(50, 60):  # written after the last flush: may be lost
    writer.write(0, 1_000_000_000 + i * 10_000_000, TS.serialize_cdr(TS.types[STRING](data=f'm{{i}}'), STRING))
os.kill(os.getpid(), signal.SIGKILL)
"""


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_killed_writer_keeps_what_was_flushed(tmp_path, storage):
    """A writer SIGKILLed after a flush: no close, no metadata.yaml; reindex recovers at least the flushed part."""
    import subprocess
    import sys

    bag = tmp_path / 'b'
    code = CRASH.format(bag=str(bag), storage=storage)
    # the child imports this module as the suite does: with test/ (the helpers' package root) on its path
    env = {**os.environ, 'PYTHONPATH': str(Path(__file__).resolve().parents[1])}
    proc = subprocess.run([sys.executable, '-c', code], check=False, capture_output=True, text=True, timeout=60,
                          env=env)
    assert proc.returncode == -9, proc.stderr
    assert not (bag / 'metadata.yaml').exists()
    report = reindex(bag)
    assert 'recovered' in str(report)
    got = read_strings(bag)
    assert got[:50] == [f'm{i}' for i in range(50)]
    assert got == [f'm{i}' for i in range(len(got))]


def test_reindex_of_a_closed_bag_keeps_it(tmp_path):
    bag = tmp_path / 'b'
    write_bag(bag, 'mcap', 30, max_duration_ns=100_000_000).close()
    before = {p.name: p.read_bytes() for p in bag.glob('*.mcap')}
    meta = YAML(typ='safe').load((bag / 'metadata.yaml').read_text())
    reindex(bag)
    assert {p.name: p.read_bytes() for p in bag.glob('*.mcap')} == before
    assert YAML(typ='safe').load((bag / 'metadata.yaml').read_text()) == meta


def test_topic_filter():
    f = TopicFilter(all_topics=True, exclude_regex='^/rosout$')
    assert f('/a/b') and not f('/rosout') and not f('/_hidden/x')
    assert TopicFilter(topics=['a', '/_h'])('/a') and TopicFilter(topics=['/_h'])('/_h')
    r = TopicFilter(regex='^/msbs/', exclude_regex='currents')
    assert r('/msbs/plant/pose') and not r('/msbs/amplifier/currents') and not r('/other')
    with pytest.raises(BagError, match='nothing to record'):
        TopicFilter()
    with pytest.raises(BagError, match='bad regular expression'):
        TopicFilter(regex='(')


def test_default_output_is_under_bags():
    assert default_output(datetime(2024, 6, 13, 10, 37, 51)) == Path('bags/rosbag2_2024_06_13-10_37_51')
