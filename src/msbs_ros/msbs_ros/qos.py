"""QoS profiles of the emulated rig, by the names the interface table uses (see :mod:`msbs_ros.topics`).

The per-period data chain (true pose -> measured pose -> current command -> currents) is ``stream``: reliable,
keep last 1000, so no period's message is lost on a loaded machine (a lost message would stall lockstep and be a
deadline miss in realtime); transient local in lockstep, so a node that matches late still gets the message in
flight.  Time-stamped "effective at" commands (setpoints, external wrenches) are ``commands``: reliable,
transient local, deep enough for a whole schedule published ahead.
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


def chain_input(mode: str) -> QoSProfile:
    """QoS of a chain node's subscription to the chain (the publishers use ``profile('stream', mode)``)."""
    return LOCKSTEP_INPUT if mode == 'lockstep' else profile('stream', mode)


def profile(name: str, mode: str) -> QoSProfile:
    """The QoS profile for a topic whose table entry says ``name``, in time mode ``mode``.

    ``name``: 'stream' (the per-period data chain: sensor data in realtime, lockstep profile in lockstep),
    'commands', 'reliable', 'clock', 'diagnostics'.
    """
    if mode not in MODES:
        msg = f'time mode {mode!r} unknown; expected one of {MODES}'
        raise ValueError(msg)
    if name == 'stream':
        return LOCKSTEP if mode == 'lockstep' else REALTIME
    table = {'commands': COMMANDS, 'events': EVENTS, 'reliable': RELIABLE, 'clock': CLOCK, 'diagnostics': DIAGNOSTICS}
    try:
        return table[name]
    except KeyError:
        msg = f'QoS name {name!r} unknown; expected stream, {", ".join(table)}'
        raise ValueError(msg) from None
