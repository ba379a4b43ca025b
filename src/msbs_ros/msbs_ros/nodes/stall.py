"""A stall of the lockstep chain: simulated time standing still, and the one line that names its cause.

The plant waits for the currents of each period; when none come for ``stall_timeout`` (before the launch's first
period: ``start_timeout``), the chain upstream of it has stopped.  The line names the first chain topic whose
publishing node went silent (its /diagnostics, published every second, stopped before the stall began), so a
SIGSTOPped or hung node is named, not merely the plant's missing input.
"""
from __future__ import annotations

import time

from msbs_ros import topics
from msbs_ros.process import EXIT_STALL, EXIT_START

#: the chain upstream of the plant's currents, in order
CHAIN = (topics.MEASURED_POSE, topics.CURRENT_COMMAND, topics.COIL_CURRENTS)
#: the chain's nodes upstream of the plant (the ones a stall or a reset waits for)
UPSTREAM_NODES = tuple(n for n in topics.CHAIN_NODES if n != topics.PLANT)


def silent_upstream(node, peers: dict[str, tuple[float, dict[str, str]]], now: float,
                    idle: float) -> tuple[str, str]:
    """(node, topic): the first chain topic with a publisher upstream of the plant whose last /diagnostics report
    (``peers``: node -> (monotonic time, values)) is older than ``idle`` s; else the currents' publisher."""
    for chain_topic in CHAIN:
        for info in node.get_publishers_info_by_topic(chain_topic):
            if info.node_name not in UPSTREAM_NODES:
                continue  # a stray publisher is named by the guards, not blamed for the stall
            seen = peers.get(info.node_name)
            if seen is None or now - seen[0] > idle:
                return info.node_name, chain_topic
    pubs = [i.node_name for i in node.get_publishers_info_by_topic(topics.COIL_CURRENTS)
            if i.node_name in UPSTREAM_NODES]
    return (pubs[0] if pubs else 'amplifier (no publisher left)'), topics.COIL_CURRENTS


def stall_failure(t: float, idle: float, culprit: str, topic: str, first: bool, silent: str = '') -> tuple[int, str]:
    """(exit code, message) of a chain standing still at simulated ``t`` for ``idle`` s: ``first``, before the
    launch's first period (exit 3, ``silent``: the start checks' list of silent nodes), else a stall (exit 5)."""
    if first:
        return EXIT_START, (f'start: no first period within {idle:.1f} s: no message on {topic} for t = 0; node '
                            f'{culprit} is not responding{silent}')
    return EXIT_STALL, (f'stall: simulated time stuck at t = {t:.3f} s for {idle:.1f} s: no message on {topic} for '
                        f'this period; node {culprit} is not responding')


def stall_limit(params, first: bool) -> float:
    """s of standing still that is a stall: ``stall_timeout``; ``first`` (before the launch's first period) at
    least ``start_timeout`` (the chain's first pass also waits for the links the plant cannot see match)."""
    return max(params['stall_timeout'], params['start_timeout']) if first else params['stall_timeout']


def report_stall(plant, idle: float) -> None:
    """Simulated time stood still ``idle`` s at ``plant`` (a :class:`~msbs_ros.nodes.plant.PlantNode`: its
    ``peers``, ``k``, ``epoch`` and start ``checks``): it fails with the line that names the silent node."""
    culprit, topic = silent_upstream(plant, plant.peers, time.monotonic(), idle)
    first = plant.k == 0 and plant.epoch == 0
    plant.fail(*stall_failure(plant.k * plant.dt, idle, culprit, topic, first,
                              plant.checks.silent_nodes() if first else ''))
