"""Bags that detect their own damage, without ROS: CRCs written, compression, damaged chunks reported with byte
range and count by info/analyze/export (exit 2 unless --allow-damaged), reindex counts what it cannot recover,
streams, leaves no temporary file, and the readers of other projects read what we write."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from msbs_ros.bag.info import read_bag_info
from msbs_ros.bag.reindex import reindex
from msbs_ros.bag.storage import BagWriter
from msbs_testing.bagtools import run_cli, snapshot
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from ruamel.yaml import YAML

TS = get_typestore(Stores.ROS2_JAZZY)
STRING = 'std_msgs/msg/String'
N = 3000


def write_bag(path: Path, compression: str = 'none', n: int = N, flush_every: int = 100, **kw) -> Path:
    with BagWriter(path, 'mcap', compression=compression, **kw) as w:
        h = w.add_topic('/s', STRING, TS.generate_msgdef(STRING, ros_version=2)[0], TS.hash_rihs01(STRING))
        for i in range(n):
            w.write(h, 1_000_000_000 + i * 1_000_000, TS.serialize_cdr(TS.types[STRING](data=f'message {i:06d}'),
                                                                        STRING), publish_time=i)
            if i % flush_every == flush_every - 1:
                w.flush()  # as the recorder does every 0.5 s: many small chunks
    return path


def chunks(path: Path) -> list:
    with path.open('rb') as fh:
        return [r for r in StreamReader(fh, emit_chunks=True).records if type(r).__name__ == 'Chunk']


def strings(bag: Path) -> list[str]:
    with AnyReader([bag], default_typestore=TS) as reader:
        return [reader.deserialize(d, c.msgtype).data for c, _, d in reader.messages()]


@pytest.mark.parametrize('compression', ['none', 'zstd', 'lz4'])
def test_chunks_carry_crcs_and_compression_and_read_back_everywhere(tmp_path, compression):
    bag = write_bag(tmp_path / 'b', compression)
    (mcap,) = bag.glob('*.mcap')
    cs = chunks(mcap)
    assert len(cs) == N // 100 and all(c.uncompressed_crc != 0 for c in cs)
    assert {c.compression for c in cs} == {'' if compression == 'none' else compression}
    assert strings(bag) == [f'message {i:06d}' for i in range(N)]  # rosbags
    with mcap.open('rb') as fh:  # mcap + mcap-ros2-support, with CRC validation
        reader = make_reader(fh, decoder_factories=[DecoderFactory()], validate_crcs=True)
        got = [(m.log_time, m.publish_time, d.data) for _, _, m, d in reader.iter_decoded_messages()]
        (channel,) = reader.get_summary().channels.values()
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert got == [(1_000_000_000 + i * 1_000_000, i, f'message {i:06d}') for i in range(N)]
    assert channel.metadata['topic_type_hash'] == TS.hash_rihs01(STRING) and 'offered_qos_profiles' in channel.metadata
    assert 'serialized_metadata' in meta['rosbag2']  # the rosbag2 metadata record, as rosbag2_storage_mcap
    info = YAML(typ='safe').load(meta['rosbag2']['serialized_metadata'])
    assert info['version'] == 9 and info['message_count'] == N


def zero_inside_a_chunk(mcap: Path, which: int) -> int:
    """Zero 4 KB (or what there is) inside chunk number ``which``; returns the first byte zeroed."""
    data = bytearray(mcap.read_bytes())
    with mcap.open('rb') as fh:
        index = make_reader(fh).get_summary().chunk_indexes[which]
    at = index.chunk_start_offset + 100
    size = min(4096, index.chunk_length - 200)
    data[at:at + size] = bytes(size)
    mcap.write_bytes(bytes(data))
    return at


@pytest.mark.parametrize('compression', ['none', 'zstd'])
def test_a_zeroed_block_is_reported_by_info_analyze_export_and_counted_by_reindex(tmp_path, compression):
    lost = 500 if compression == 'zstd' else 100  # messages per chunk
    bag = write_bag(tmp_path / 'b', compression, flush_every=lost)
    (mcap,) = bag.glob('*.mcap')
    at = zero_inside_a_chunk(mcap, 2)
    before = snapshot(bag)
    for verb in ('info', 'export', 'analyze'):
        code, out, err = run_cli('bag', verb, str(bag), *(['-o', str(tmp_path / 'csv')] if verb == 'export' else []))
        assert code == 2, (verb, out, err)
        (line,) = err.strip().splitlines()
        assert str(mcap) in line and f'{lost} messages lost' in line and '--allow-damaged' in line, line
        start, end = (int(x) for x in line.split('bytes ')[1].split(' ')[0].split('-'))
        assert start <= at < end, (start, at, end)
    assert snapshot(bag) == before  # never written
    code, out, err = run_cli('bag', 'info', '--allow-damaged', str(bag))
    assert code == 0 and 'Damaged:' in out and f'{lost} messages lost' in out
    code, out, err = run_cli('bag', 'export', '--allow-damaged', str(bag), '-o', str(tmp_path / 'csv'))
    assert code == 0 and 'warning' in err
    rows = (tmp_path / 'csv' / 's.csv').read_text().splitlines()
    assert len(rows) == 1 + N - lost
    assert snapshot(bag) == before

    report = reindex(bag)
    assert f'could not recover {lost} messages' in str(report), report
    assert report.lost == lost and report.messages == N - lost
    got = strings(bag)
    assert len(got) == N - lost and got == sorted(got)
    meta = YAML(typ='safe').load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['message_count'] == N - lost and meta['custom_data'] == {'msbs_reindex_lost': str(lost)}
    assert sorted(p.name for p in bag.iterdir()) == ['b_0.mcap', 'metadata.yaml']  # no temporary file
    code, out, _ = run_cli('bag', 'info', str(bag))
    assert code == 0 and f'Reindex lost:      {lost} messages' in out


def test_reindex_of_a_truncated_file_streams_and_leaves_no_temporary_file(tmp_path):
    bag = write_bag(tmp_path / 'b', 'zstd')
    (mcap,) = bag.glob('*.mcap')
    (bag / 'metadata.yaml').unlink()
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) // 2])  # as a killed recorder leaves it: no summary, a cut record
    (bag / '.b_0.mcap.reindex').write_bytes(b'left by a reindex that was killed')
    report = reindex(bag)
    assert 'recovered' in str(report) and 'cut short' in str(report)
    got = strings(bag)
    assert len(got) > N // 3 and got == [f'message {i:06d}' for i in range(len(got))]
    assert sorted(p.name for p in bag.iterdir()) == ['b_0.mcap', 'metadata.yaml']
    assert read_bag_info(bag).message_count == len(got)


def test_info_on_a_bare_mcap_equals_the_folder(tmp_path):
    bag = write_bag(tmp_path / 'b', 'lz4')
    (mcap,) = bag.glob('*.mcap')
    lone = tmp_path / 'lone.mcap'
    shutil.copy(mcap, lone)
    folder, bare = read_bag_info(bag), read_bag_info(lone)
    assert (bare.message_count, bare.start, bare.duration, bare.ros_distro) == \
        (folder.message_count, folder.start, folder.duration, 'jazzy')
    assert [(t.name, t.type, t.count) for t in bare.topics] == [(t.name, t.type, t.count) for t in folder.topics]
    code, out, _ = run_cli('bag', 'info', str(lone))
    assert code == 0 and f'Messages:          {N}' in out


def test_info_lists_service_event_topics_as_services(tmp_path):
    bag = tmp_path / 'svc'
    with BagWriter(bag, 'mcap') as w:
        h = w.add_topic('/s', STRING, '', TS.hash_rihs01(STRING))
        e = w.add_topic('/msbs/reset/_service_event', 'std_srvs/srv/Trigger_Event', '', '')
        for i in range(5):
            w.write(h, i + 1, TS.serialize_cdr(TS.types[STRING](data='x'), STRING))
        for i in range(3):
            w.write(e, i + 10, b'\x00\x01\x00\x00')
    code, out, _ = run_cli('bag', 'info', str(bag))
    assert code == 0, out
    assert 'Messages:          5\n' in out and 'Service:           1\n' in out
    assert 'Service information: Service: /msbs/reset | Type: std_srvs/srv/Trigger | Event Count: 3 | ' \
           'Serialization Format: cdr' in out
    assert '_service_event' not in out.split('Service:')[0]  # not among the topics


def test_reindex_symlink_loop_is_one_line(tmp_path):
    loop = tmp_path / 'loop'
    loop.symlink_to(loop)
    code, _, err = run_cli('bag', 'reindex', str(loop))
    assert code == 2 and 'symbolic link' in err and len(err.strip().splitlines()) == 1


def test_analyze_refuses_a_topic_of_the_wrong_type(tmp_path):
    bag = tmp_path / 'wrong'
    with BagWriter(bag, 'mcap') as w:
        h = w.add_topic('/msbs/plant/pose', STRING, '', TS.hash_rihs01(STRING))
        w.write(h, 1, TS.serialize_cdr(TS.types[STRING](data='x'), STRING))
    code, _, err = run_cli('bag', 'analyze', str(bag))
    assert code == 2 and 'expects geometry_msgs/msg/PoseStamped' in err and 'Traceback' not in err
