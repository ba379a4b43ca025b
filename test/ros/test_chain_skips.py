"""A realtime chain node that never sees some periods' input says so at once (``periods skipped`` and the first
one's t in /diagnostics): the run may part from lockstep from that period on, and the two-host and realtime tests
judge a run against exactly that account.  Here the amplifier, whose DAC holds the previous command over the gap."""
from __future__ import annotations

import rclpy
from msbs_ros.nodes.base import FIRST_SKIP

from msbs_ros import conversions as cv


def test_the_amplifier_reports_commands_it_never_received(domain_id):
    from msbs_ros.nodes.amplifier import AmplifierNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id, args=['x', '--ros-args', '-p', 'mode:=realtime'])
    amp = AmplifierNode(context=ctx)
    published = []
    amp.pub.publish = published.append  # what the amplifier makes of each command, in order
    try:
        n = len(amp.coils)
        for k in (0, 1, 4, 5):  # the commands of periods 2 and 3 never arrive
            amp.on_command(cv.currents_msg(k * amp.dt_ns, [0.1 * (k + 1)] * n, names=amp.coils))
        assert amp.health.values[FIRST_SKIP] == f'{2 * amp.dt:.3f}'
        assert amp.health.counters['periods skipped'] == 2
        assert amp.health.counters['commands missing (held)'] == 2
        # one currents message per period, none left out: the held periods carry period 1's command
        stamps = [cv.stamp_to_ns(m.header.stamp) for m in published]
        assert stamps == [stamps[0] + j * amp.dt_ns for j in range(len(stamps))]
    finally:
        amp.destroy_node()
        rclpy.shutdown(context=ctx)
