"""Recorder acceptance: round trip, independent reader, clean close on SIGINT/SIGTERM, SIGKILL + reindex."""
from __future__ import annotations

import pytest
from msbs_ros.bag.info import read_bag_info
from msbs_ros.bag.reindex import reindex
from msbs_testing.bagtools import read_raw, run_cli, typestore
from msbs_testing.talker import LATE, TOPICS, make
from rclpy.serialization import deserialize_message

TYPESTORE = typestore()
ALL_TOPICS = (*TOPICS, LATE)


def same_messages(topic: str, datas: list[bytes]) -> bool:
    cls = type(make(topic, 0))
    return all(deserialize_message(data, cls) == make(topic, seq) for seq, data in enumerate(datas))


@pytest.mark.parametrize('name', ['A', 'B'])
def test_signal_gives_complete_bag_equal_to_what_was_sent(session, name):
    bag = session.bags[name]
    assert session.returncodes[name] == 0, session.stderr[name]
    assert (bag / 'metadata.yaml').is_file()
    info = read_bag_info(bag)
    assert info.storage == session.storage[name]
    assert info.ros_distro == 'jazzy' and info.version == 9
    assert {t.name: t.count for t in info.topics} == session.sent  # zero drops, late topic discovered
    raw = read_raw(bag)
    for topic in ALL_TOPICS:
        got = raw[topic]
        assert len(got) == session.sent[topic]
        # equal to what was sent, in order (compared decoded: CDR padding bytes are not specified)
        assert same_messages(topic, [data for _, data, _ in got]), topic
        assert [ts for ts, _, _ in got] == sorted(ts for ts, _, _ in got)
    # decodes with the Jazzy typestore and equals what was sent
    for seq, (_, data, msgtype) in enumerate(raw['/t/pose']):
        msg = TYPESTORE.deserialize_cdr(data, msgtype)
        assert msg.pose.position.x == pytest.approx(seq * 1e-3, abs=0)
        assert msg.header.frame_id == 'msbs_rig'
    joint = TYPESTORE.deserialize_cdr(raw['/t/joint'][7][1], 'sensor_msgs/msg/JointState')
    assert list(joint.effort) == [7 + 0.5 * i for i in range(8)] and list(joint.name)[3] == 'coil3'


@pytest.mark.parametrize('name', ['A', 'B'])
def test_publisher_qos_is_recorded(session, name):
    info = read_bag_info(session.bags[name])
    for topic in info.topics:
        (qos,) = topic.offered_qos_profiles  # one publisher each
        # what DDS discovery announces (history and depth are not announced: rosbag2 records them so too)
        assert (qos['reliability'], qos['liveliness']) == ('reliable', 'automatic')
        assert qos['durability'] == ('transient_local' if topic.name == LATE else 'volatile')
        assert topic.type_description_hash == TYPESTORE.hash_rihs01(topic.type)


def test_mcap_opens_with_independent_reader(session):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    (path,) = sorted(session.bags['A'].glob('*.mcap'))
    counts: dict[str, int] = {}
    xs = []
    with path.open('rb') as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == sum(session.sent.values())
        for _schema, channel, _message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == '/t/pose':
                xs.append(decoded.pose.position.x)
    assert counts == session.sent
    assert xs == [pytest.approx(i * 1e-3, abs=0) for i in range(len(xs))]


@pytest.mark.parametrize('name', ['C', 'D'])
def test_sigkill_loses_at_most_the_last_second_and_reindex_recovers(session, name):
    bag = session.bags[name]
    assert not (bag / 'metadata.yaml').exists()
    code, _, err = run_cli('bag', 'info', str(bag))
    assert code == 2 and 'reindex' in err and str(bag) in err and len(err.strip().splitlines()) == 1
    report = reindex(bag)
    # an MCAP cut short is always rebuilt from its records; a SQLite bag reports a recovery only when the kill
    # landed inside a transaction (its journal rolled back), else its committed rows are whole already
    assert str(report).startswith(f'Reindexed {bag}') and ('recovered' in str(report) or session.storage[name] ==
                                                           'sqlite3'), str(report)
    raw = read_raw(bag)  # readable again, with metadata
    info = read_bag_info(bag)
    before_kill = sum(1 for t in session.publish_times if t < session.kill_time - 1.0)
    for topic in TOPICS:
        got = [data for _, data, _ in raw.get(topic, [])]
        n = len(got)
        assert same_messages(topic, got), topic  # a clean prefix of what was sent
        assert n >= before_kill, f'{topic}: {n} messages kept, {before_kill} were published >1 s before the kill'
        assert n < session.sent[topic]  # the kill really happened mid-stream
        assert {t.name: t.count for t in info.topics}[topic] == n
    assert LATE not in raw
    if session.storage[name] == 'mcap':
        from mcap.reader import make_reader

        with next(bag.glob('*.mcap')).open('rb') as fh:
            assert sum(1 for _ in make_reader(fh).iter_messages()) == info.message_count


def test_info_layout(session):
    code, out, _ = run_cli('bag', 'info', str(session.bags['A']))
    assert code == 0
    lines = out.splitlines()
    labels = [line[:19] for line in lines[1:10]]
    assert labels == ['Files:             ', 'Bag size:          ', 'Storage id:        ', 'ROS Distro:        ',
                      'Duration:          ', 'Start:             ', 'End:               ', 'Messages:          ',
                      'Topic information: ']
    assert lines[1].endswith('run_A_0.mcap') and lines[3].endswith('mcap') and lines[4].endswith('jazzy')
    assert lines[8] == f'Messages:          {sum(session.sent.values())}'
    topic_lines = [line[19:] for line in lines[9:9 + len(ALL_TOPICS)]]
    assert sorted(topic_lines) == sorted(
        f'Topic: {t} | Type: {ty} | Count: {session.sent[t]} | Serialization Format: cdr'
        for t, ty in [('/t/pose', 'geometry_msgs/msg/PoseStamped'), ('/t/joint', 'sensor_msgs/msg/JointState'),
                      ('/t/str', 'std_msgs/msg/String'), ('/t/late', 'std_msgs/msg/String')])


def test_export_csv_flattens_fields_by_name(session, tmp_path):
    import csv

    code, _, _ = run_cli('bag', 'export', str(session.bags['B']), '--topics', '/t/pose', '/t/joint',
                           '--format', 'csv', '-o', str(tmp_path))
    assert code == 0
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files == ['t__joint.csv', 't__pose.csv']
    with (tmp_path / 't__pose.csv').open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == session.sent['/t/pose']
    assert [float(r['pose.position.x']) for r in rows] == [i * 1e-3 for i in range(len(rows))]
    assert rows[5]['header.frame_id'] == 'msbs_rig' and rows[1500 // 1000]['header.stamp.nanosec'] == '1000000'
    with (tmp_path / 't__joint.csv').open() as fh:
        joint = list(csv.DictReader(fh))
    assert float(joint[3]['effort[2]']) == 4.0 and joint[3]['name[7]'] == 'coil7'


def test_record_refuses_existing_output(session):
    code, _, err = run_cli('bag', 'record', '--all', '-o', str(session.bags['A']))
    assert code == 2 and 'exists already' in err and str(session.bags['A']) in err
