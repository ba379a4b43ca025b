"""``msbs bag play`` into two recorders: bytes, topic filter, start offset, rate, /clock and --use-sim-time."""
from __future__ import annotations

import signal
import time

from msbs_ros.bag.info import read_bag_info
from msbs_testing.bagtools import msbs, read_raw, stop, typestore
from msbs_testing.graph import Probe, wait_until
from rosbags.highlevel import AnyReader

RATE, OFFSET = 2.0, 0.5
TS = typestore()


def test_play_republishes_with_timing_clock_and_filters(session, tmp_path, domain_id):
    src = session.bags['A']
    info = read_bag_info(src)
    domain = domain_id
    sim = msbs('bag', 'record', '--use-sim-time', '-e', '^/(t/str|t/pose|clock)$', '-o', 'sim', '--node-name',
               'rec_sim', cwd=tmp_path, domain=domain)
    wall = msbs('bag', 'record', '--topics', '/t/str', '-o', 'wall', '--node-name', 'rec_wall', cwd=tmp_path,
                domain=domain)
    try:
        player = msbs('bag', 'play', str(src), '--topics', '/t/str', '--rate', str(RATE), '--clock', '100',
                      '--start-offset', str(OFFSET), '--delay', '5', cwd=tmp_path, domain=domain)
        _, err = player.communicate(timeout=60)
        assert player.returncode == 0, err
        time.sleep(0.3)
    finally:
        codes = [stop(p, signal.SIGINT) for p in (sim, wall)]
    assert all(c == 0 for c, _ in codes), codes

    first = info.start + int(OFFSET * 1e9)
    original = [(ts, data) for ts, data, _ in read_raw(src)['/t/str'] if ts >= first]
    for name in ('sim', 'wall'):
        raw = read_raw(tmp_path / name)
        assert '/t/pose' not in raw  # --topics filter of the player
        assert [d for _, d, _ in raw['/t/str']] == [d for _, d in original], name  # same bytes, same order

    # --rate: wall-clock receive times span the original span / RATE (loose bounds: shared 2-core machine)
    stamps = [ts for ts, _, _ in read_raw(tmp_path / 'wall')['/t/str']]
    ratio = (stamps[-1] - stamps[0]) / (original[-1][0] - original[0][0])
    assert 0.8 / RATE < ratio < 1.5 / RATE, ratio

    # --clock drives /clock from bag time; the --use-sim-time recorder stamps with it
    with AnyReader([tmp_path / 'sim'], default_typestore=typestore()) as reader:
        clock = [reader.deserialize(d, c.msgtype).clock for c, _, d in reader.messages()
                 if c.topic == '/clock']
    clock_ns = [c.sec * 1_000_000_000 + c.nanosec for c in clock]
    assert len(clock_ns) > 10 and clock_ns == sorted(clock_ns)
    assert first - 1e8 <= clock_ns[0] and clock_ns[-1] <= info.end + 1e9
    sim_stamps = [ts for ts, _, _ in read_raw(tmp_path / 'sim')['/t/str']]
    in_bag_time = sum(first - 2e8 <= ts <= info.end + 1e9 for ts in sim_stamps)
    assert in_bag_time >= 0.9 * len(sim_stamps)  # bag time, not today's wall time


DELAY = 2.0


def test_play_loop_repeats_the_bag_until_stopped_with_the_delay_before_every_pass(session, tmp_path, domain_id):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    src = session.bags['A']
    original = [TS.deserialize_cdr(d, 'std_msgs/msg/String').data for _, d, _ in read_raw(src)['/t/str']]
    n = len(original)
    probe = Probe(domain_id)
    got: list[tuple[int, str]] = []  # (source timestamp ns, text): the publish time, not the (loaded) receipt
    probe.node.create_subscription(String, '/t/str', lambda m, info: got.append((info['source_timestamp'], m.data)),
                                   QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    player = msbs('bag', 'play', str(src), '--topics', '/t/str', '--rate', '4', '--loop', '--delay', str(DELAY),
                  cwd=tmp_path, domain=domain_id)
    try:
        # the probe may match during the first pass (discovery): two whole passes after that are enough
        assert wait_until(lambda: len(got) >= 3 * n, 120), len(got)
        assert player.poll() is None, 'player with --loop ended by itself'
        code, _ = stop(player, signal.SIGINT)
        assert code in (0, 130)  # stopped by Ctrl-C: 130, the shell's convention, or a clean 0
    finally:
        if player.poll() is None:
            stop(player, signal.SIGKILL)
        probe.close()
    texts = [d for _, d in got]
    i = texts.index(original[0])  # the first pass the probe saw from its start
    assert texts[i:i + n] == original and texts[i + n:i + 2 * n] == original  # each pass from the start, in order
    # rosbag2's --delay: a sleep before every pass (a lower bound: it cannot come out shorter)
    assert got[i + n][0] - got[i + n - 1][0] >= DELAY * 1e9
