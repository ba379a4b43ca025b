"""QoS profiles of the emulated rig, by the names the interface table uses (see :mod:`msbs_ros.topics`).

The per-period data chain (true pose -> measured pose -> current command -> currents) is ``stream``: the
publishers are reliable, keep last 1000, so an observer may fall behind without losing a period; transient local
in lockstep, so a node that matches late still gets the message in flight.  The chain nodes' own subscriptions
differ by mode: lockstep keeps all (every period, in order), realtime keeps the newest :data:`REALTIME_DEPTH`
(latest-value semantics, as an ADC or a DAC has them: a message that a newer one overtakes in the reader's queue
is superseded, so a stall costs at most the stall, never a backlog of queued periods).  Time-stamped "effective
at" commands (setpoints, external wrenches) are ``commands``: reliable, transient local, deep enough for a whole
schedule published ahead.
"""
from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

#: depth of the command topics: a whole experiment schedule must fit (the drag sweep has a few dozen entries)
COMMAND_DEPTH = 1000

#: realtime stream: every period's message reaches the next stage (the plant decides by the stamps what is late);
#: an observer (driver, recorder) may fall up to 1000 periods behind without losing one
REALTIME = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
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
#: the scene for viewers: the newest whole scene reaches a late viewer (RViz, Foxglove, a recorder)
SCENE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: a sampling reader of a stream (the scene, a live view): only the newest message matters, never back-pressure
SAMPLE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
#: batches of a stream for observers that need every period (the pose batch): reliable, a second of batches deep in
#: realtime; in lockstep transient local and 10,000 periods deep, so an observer that matches late still gets the
#: first periods and one starved for seconds (a reset's two runs queued behind each other) loses none
BATCH_REALTIME = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
BATCH_LOCKSTEP = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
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


#: lockstep chain subscriptions: keep all, so a flood from a stray publisher can delay but never evict the
#: expected publisher's message of the current period (the flood's messages are refused on receipt)
LOCKSTEP_INPUT = QoSProfile(
    history=HistoryPolicy.KEEP_ALL,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


#: realtime chain subscriptions keep this many messages: the largest burst the chain publishes by design (the
#: laser sensor's first pose gives the sample of that period and the pipelined next one; the amplifier's first
#: command gives its delay line's first outputs), so no start-up message is superseded, and a node that falls
#: behind is at most this many periods late
REALTIME_DEPTH = 2
REALTIME_INPUT = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=REALTIME_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


def chain_input(mode: str) -> QoSProfile:
    """QoS of a chain node's subscription to the chain (the publishers use ``profile('stream', mode)``):
    lockstep keeps all, realtime the newest :data:`REALTIME_DEPTH` (latest value)."""
    if mode not in MODES:
        msg = f'time mode {mode!r} unknown; expected one of {MODES}'
        raise ValueError(msg)
    return LOCKSTEP_INPUT if mode == 'lockstep' else REALTIME_INPUT


def profile(name: str, mode: str) -> QoSProfile:
    """The QoS profile for a topic whose table entry says ``name``, in time mode ``mode``.

    ``name``: 'stream' (the per-period data chain: sensor data in realtime, lockstep profile in lockstep),
    'batch' (batches of a stream), 'commands', 'events', 'scene', 'sample', 'reliable', 'clock', 'diagnostics'.
    """
    if mode not in MODES:
        msg = f'time mode {mode!r} unknown; expected one of {MODES}'
        raise ValueError(msg)
    if name == 'stream':
        return LOCKSTEP if mode == 'lockstep' else REALTIME
    if name == 'batch':
        return BATCH_LOCKSTEP if mode == 'lockstep' else BATCH_REALTIME
    table = {'commands': COMMANDS, 'events': EVENTS, 'scene': SCENE, 'sample': SAMPLE, 'reliable': RELIABLE,
             'clock': CLOCK, 'diagnostics': DIAGNOSTICS}
    try:
        return table[name]
    except KeyError:
        msg = f'QoS name {name!r} unknown; expected stream, batch, {", ".join(table)}'
        raise ValueError(msg) from None
