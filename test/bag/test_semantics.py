"""rosbag2 Jazzy semantics: publish time = source timestamp, log time = receive time; nothing before the first
/clock with --use-sim-time; play --clock does not replay a recorded /clock; QoS fallback with a warning;
-a vs --all-topics; the player's and the recorder's services through ``msbs bag ctl``."""
from __future__ import annotations

import signal
import subprocess

from mcap.reader import make_reader
from msbs_ros.bag.control import TRIGGER
from msbs_ros.bag.offered_qos import play_qos
from msbs_ros.bag.recorder import TopicFilter
from msbs_ros.bag.storage import BagWriter
from msbs_ros.clients.services import call
from msbs_testing.bagtools import msbs, read_raw, stop, typestore
from msbs_testing.graph import Probe, wait_until
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

TS = typestore()
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
LATCHED = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def qos(reliability: QosReliability) -> Qos:
    t = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, 10, reliability, QosDurability.VOLATILE, t, t, QosLiveliness.AUTOMATIC, t, False)


def ctl(domain: int, cwd, *args: str) -> tuple[int, str]:
    proc = msbs('bag', 'ctl', *args, cwd=cwd, domain=domain)
    out, err = proc.communicate(timeout=60)
    return proc.returncode, out.strip() + err.strip()


def test_publish_time_is_the_source_timestamp_and_log_time_the_receive_time(session):
    (path,) = session.bags['A'].glob('*.mcap')
    with path.open('rb') as fh:
        msgs = [(c.topic, m.publish_time, m.log_time) for _, c, m in make_reader(fh).iter_messages()]
    assert len(msgs) == sum(session.sent.values())
    assert all(pub < log for _, pub, log in msgs)  # sent before received, two clocks of one host
    for topic in session.sent:
        pubs = [pub for t, pub, _ in msgs if t == topic]
        assert pubs == sorted(pubs) and len(set(pubs)) == len(pubs), topic


def test_all_means_topics_and_services_all_topics_only_topics():
    event, etype = '/reset/_service_event', 'std_srvs/srv/Trigger_Event'
    assert TopicFilter(all_topics=True, all_services=True)(event, etype)  # -a
    assert not TopicFilter(all_topics=True)(event, etype)  # --all-topics
    assert TopicFilter(all_topics=True)('/t/x', 'std_msgs/msg/String')
    only_services = TopicFilter(all_services=True)  # --all-services
    assert only_services(event, etype) and not only_services('/t/x', 'std_msgs/msg/String')
    assert TopicFilter(services=['/reset'])(event, etype) and not TopicFilter(services=['/other'])(event, etype)


def test_play_qos_falls_back_when_offers_differ():
    same, mixed = play_qos([qos(QosReliability.BEST_EFFORT)] * 2), play_qos(
        [qos(QosReliability.BEST_EFFORT), qos(QosReliability.RELIABLE)])
    assert not same[1] and same[0].reliability == ReliabilityPolicy.BEST_EFFORT and same[0].depth == 10
    assert mixed[1] and mixed[0].reliability == ReliabilityPolicy.RELIABLE and mixed[0].depth == 10


def test_sim_time_writes_nothing_before_the_first_clock(tmp_path, domain_id):
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    rec = msbs('bag', 'record', '--use-sim-time', '-e', '^/(pre|post|clock)$', '-o', 'sim', cwd=tmp_path,
               domain=domain_id)
    probe = Probe(domain_id)
    try:
        pre = probe.node.create_publisher(String, '/pre', LATCHED)
        assert wait_until(lambda: pre.get_subscription_count() >= 1, 30), 'recorder did not subscribe'
        for i in range(5):
            pre.publish(String(data=f'pre {i}'))
        from rclpy.duration import Duration
        assert pre.wait_for_all_acked(Duration(seconds=10))  # received by the recorder, before any /clock
        clock = probe.node.create_publisher(Clock, '/clock', RELIABLE)
        post = probe.node.create_publisher(String, '/post', RELIABLE)
        assert wait_until(lambda: clock.get_subscription_count() >= 1 and post.get_subscription_count() >= 1, 30)
        for i in range(20):
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = 42, i * 1_000_000
            clock.publish(msg)
            post.publish(String(data=f'post {i}'))
        assert clock.wait_for_all_acked(Duration(seconds=10)) and post.wait_for_all_acked(Duration(seconds=10))
    finally:
        probe.close()
        code, err = stop(rec, signal.SIGINT)
    assert code == 0, err
    raw = read_raw(tmp_path / 'sim')
    stamps = {t: [ts for ts, _, _ in v] for t, v in raw.items()}
    assert len(stamps['/pre']) == 5 and len(stamps['/post']) == 20
    assert min(min(v) for v in stamps.values()) >= 42_000_000_000  # nothing stamped before the first /clock
    assert len(set(stamps['/pre'])) == 1 and stamps['/pre'][0] <= min(stamps['/post'])


def test_play_clock_replaces_the_recorded_clock_and_warns_on_mixed_qos(tmp_path, domain_id):
    src = tmp_path / 'src'
    clock_t = 'rosgraph_msgs/msg/Clock'
    string_t = 'std_msgs/msg/String'
    start = 1_000_000_000_000
    with BagWriter(src, 'mcap') as w:
        hc = w.add_topic('/clock', clock_t, '', TS.hash_rihs01(clock_t), [qos(QosReliability.RELIABLE)])
        hs = w.add_topic('/t/str', string_t, '', TS.hash_rihs01(string_t),
                         [qos(QosReliability.RELIABLE), qos(QosReliability.BEST_EFFORT)])
        for i in range(100):
            c = TS.types[clock_t](clock=TS.types['builtin_interfaces/msg/Time'](sec=7, nanosec=0))
            w.write(hc, start + i * 10_000_000, TS.serialize_cdr(c, clock_t))
            w.write(hs, start + i * 10_000_000, TS.serialize_cdr(TS.types[string_t](data=f's {i}'), string_t))
    rec = msbs('bag', 'record', '-e', '^/(clock|t/str)$', '-o', 'out', cwd=tmp_path, domain=domain_id)
    try:
        player = msbs('bag', 'play', str(src), '--clock', '50', '--delay', '5', cwd=tmp_path, domain=domain_id)
        try:
            _, err = player.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            player.kill()
            raise AssertionError(f'player did not finish: {player.communicate()[1]}') from None
        assert player.returncode == 0, err
    finally:
        code, rec_err = stop(rec, signal.SIGINT)
    assert 'falling back to the default publisher profile' in err and '/t/str' in err
    assert code == 0, rec_err
    raw = read_raw(tmp_path / 'out')
    assert raw['/t/str']
    clocks = [TS.deserialize_cdr(d, clock_t).clock for _, d, _ in raw['/clock']]
    assert clocks and all(c.sec != 7 for c in clocks)  # the recorded /clock (7 s) was not replayed
    assert all(start <= c.sec * 1_000_000_000 + c.nanosec <= start + 2_000_000_000 for c in clocks)


def test_player_start_paused_play_next_set_rate_resume(session, tmp_path, domain_id):
    from std_msgs.msg import String

    src = session.bags['A']
    original = [d for _, d, _ in read_raw(src)['/t/str']]
    probe = Probe(domain_id, [(String, '/t/str', QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))])
    try:
        player = msbs('bag', 'play', str(src), '--topics', '/t/str', '--start-paused', '--node-name', 'pl',
                      cwd=tmp_path, domain=domain_id)
        assert wait_until(lambda: probe.node.count_publishers('/t/str') >= 1, 30)
        assert ctl(domain_id, tmp_path, 'pl', 'is-paused') == (0, 'paused')

        def step() -> bool:
            return call('/pl/play_next', TRIGGER, timeout=30, domain_id=domain_id).success
        # a step before the probe has matched is lost (volatile): step until one arrives, then count
        assert wait_until(lambda: step() and probe.wait_for('/t/str', 1, 2.0), 60), 'no stepped message arrived'
        first = len(probe.received['/t/str'])
        assert step() and step()
        assert probe.wait_for('/t/str', first + 2, 30)
        assert call('/pl/is_paused', TRIGGER, timeout=30, domain_id=domain_id).success
        assert len(probe.received['/t/str']) == first + 2  # paused: nothing but the steps went out
        assert ctl(domain_id, tmp_path, 'pl', 'set-rate', '20')[0] == 0
        assert ctl(domain_id, tmp_path, 'pl', 'set-rate', '-1')[0] != 0
        assert ctl(domain_id, tmp_path, 'pl', 'resume')[0] == 0
        _, err = player.communicate(timeout=60)
        assert player.returncode == 0, err
        last = TS.deserialize_cdr(original[-1], 'std_msgs/msg/String').data
        assert wait_until(lambda: probe.received['/t/str'][-1][1].data == last, 30)
    finally:
        probe.close()
        if player.poll() is None:
            player.kill()
            player.communicate()
    # from the first message the probe saw: every message once, in order (compared decoded: CDR padding bytes
    # are not specified)
    texts = [TS.deserialize_cdr(d, 'std_msgs/msg/String').data for d in original]
    got = [m.data for _, m in probe.received['/t/str']]
    assert got == texts[texts.index(got[0]):]


def test_recorder_start_paused_resume_split(tmp_path, domain_id):
    from rclpy.duration import Duration
    from std_msgs.msg import String

    rec = msbs('bag', 'record', '--topics', '/t/x', '--start-paused', '--node-name', 'rc', '-o', 'split',
               cwd=tmp_path, domain=domain_id)
    probe = Probe(domain_id)
    try:
        pub = probe.node.create_publisher(String, '/t/x', RELIABLE)
        assert wait_until(lambda: pub.get_subscription_count() >= 1, 30), 'recorder did not subscribe'

        def batch(name: str) -> None:
            for i in range(10):
                pub.publish(String(data=f'{name} {i}'))
            assert pub.wait_for_all_acked(Duration(seconds=10))

        assert ctl(domain_id, tmp_path, 'rc', 'is-paused') == (0, 'paused')
        batch('A')  # while paused: dropped
        assert ctl(domain_id, tmp_path, 'rc', 'resume')[0] == 0
        batch('B')
        assert ctl(domain_id, tmp_path, 'rc', 'split')[0] == 0
        batch('C')
    finally:
        probe.close()
        code, err = stop(rec, signal.SIGINT)
    assert code == 0, err
    bag = tmp_path / 'split'
    files = sorted(bag.glob('*.mcap'))
    assert [p.name for p in files] == ['split_0.mcap', 'split_1.mcap']

    def texts(path) -> list[str]:
        with path.open('rb') as fh:
            return [TS.deserialize_cdr(m.data, 'std_msgs/msg/String').data for _, _, m in
                    make_reader(fh).iter_messages()]
    assert texts(files[0]) == [f'B {i}' for i in range(10)]
    assert texts(files[1]) == [f'C {i}' for i in range(10)]
