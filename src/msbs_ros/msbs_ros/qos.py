"""QoS profiles of the emulated rig, by the names the interface table uses (see :mod:`msbs_ros.topics`).

Two time modes need two profiles for the per-period data chain (true pose -> measured pose -> current command ->
currents):

- realtime: ``sensor_data`` (best effort, volatile, keep last 1), as a real rig streams its samples: a late
  sample is worth less than the next one, so nothing is retransmitted or queued.
- lockstep: ``lockstep`` (reliable, transient local, keep last 1000). The plant advances only when the currents
  of the period arrive, so a lost message would stall the graph; transient local lets a subscriber that matches
  late still receive the message that is in flight.  The chain itself has one message per topic in flight, but
  an observer (the experiment driver, a recorder) may fall behind on a loaded machine: the deep history on both
  sides keeps it from losing a period (keep last 10 lost ~1.5 % of the poses with two graphs on 2 cores).

Commands that are time-stamped "effective at" (setpoints, external wrenches) are ``commands``: reliable,
transient local, keep last ``COMMAND_DEPTH``, so a whole schedule published ahead reaches late joiners.
"""
from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

#: depth of the command topics: a whole experiment schedule must fit (the drag sweep has a few dozen entries)
COMMAND_DEPTH = 1000

#: realtime stream: sensor-data QoS (best effort, volatile) with keep last 1: a stage that falls behind takes the
#: newest sample, not a queue of stale ones (depth 5 let the latency pile up to ~5 ms under load here)
SENSOR_DATA = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=qos_profile_sensor_data.reliability,
    durability=qos_profile_sensor_data.durability,
)
LOCKSTEP = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
COMMANDS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=COMMAND_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: touchdown events: a late subscriber (a recorder, a test) still sees the last 100
EVENTS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
RELIABLE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
#: what rclpy's TimeSource subscribes /clock with (best effort, depth 1): the publisher must be compatible
CLOCK = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
#: /diagnostics as diagnostic_aggregator expects it (reliable, volatile, keep last)
DIAGNOSTICS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

MODES = ('realtime', 'lockstep')


def profile(name: str, mode: str) -> QoSProfile:
    """The QoS profile for a topic whose table entry says ``name``, in time mode ``mode``.

    ``name``: 'stream' (the per-period data chain: sensor data in realtime, lockstep profile in lockstep),
    'commands', 'reliable', 'clock', 'diagnostics'.
    """
    if mode not in MODES:
        msg = f'time mode {mode!r} unknown; expected one of {MODES}'
        raise ValueError(msg)
    if name == 'stream':
        return LOCKSTEP if mode == 'lockstep' else SENSOR_DATA
    table = {'commands': COMMANDS, 'events': EVENTS, 'reliable': RELIABLE, 'clock': CLOCK, 'diagnostics': DIAGNOSTICS}
    try:
        return table[name]
    except KeyError:
        msg = f'QoS name {name!r} unknown; expected stream, {", ".join(table)}'
        raise ValueError(msg) from None
