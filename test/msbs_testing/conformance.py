"""Conformance checks of a rig implementation against the contract in :mod:`msbs_ros.topics`.

Runnable against any implementation behind the controller's topics: give it a running graph (a :class:`Probe`
on its domain that has listened for a while) and it checks the topic names and types, the publishers' QoS, the
rates, the units and frames, and what the node does when its commands stop (the watchdog).  Each check returns
a list of problems (empty = conformant), so one run reports everything at once.
"""
from __future__ import annotations

import math

import numpy as np

from msbs_ros import qos, topics

#: the topics the controller relies on (what a rig implementation must provide / accept), realtime mode
RIG_TOPICS = (topics.MEASURED_POSE, topics.COIL_CURRENTS, topics.CURRENT_COMMAND, topics.DIAGNOSTICS)
#: also published by the emulations (ground truth for analysis)
TRUTH_TOPICS = (topics.TRUE_POSE, topics.TRUE_TWIST)


def msg_class(type_name: str):
    import importlib

    pkg, _, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


def check_names_types_qos(node, names, mode: str = 'realtime') -> list[str]:
    problems = []
    graph = dict(node.get_topic_names_and_types())
    for name in names:
        spec = topics.TOPIC_BY_NAME[name]
        if name not in graph:
            problems.append(f'{name}: not in the graph')
            continue
        if graph[name] != [spec.type]:
            problems.append(f'{name}: type {graph[name]}; expected {spec.type}')
        want = qos.profile(spec.qos, mode)
        for info in node.get_publishers_info_by_topic(name):
            if info.node_name == 'probe':
                continue
            got = info.qos_profile
            if got.reliability != want.reliability or got.durability != want.durability:
                problems.append(f'{name}: publisher {info.node_name} QoS {got.reliability.name}/'
                                f'{got.durability.name}; expected {want.reliability.name}/{want.durability.name}')
    return problems


def rate(samples, window: float) -> float:
    """The stream's own rate, 1 / the median spacing of its stamps (s of stream time), from (wall time, msg)
    samples: what the stream carries, however late (or how few of) its messages reach a probe on a loaded machine.
    ``window``: only stamps within this many seconds of the newest count."""
    stamps = sorted({m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in samples})
    stamps = [t for t in stamps if t >= stamps[-1] - window * 1e9] if stamps else []
    if len(stamps) < 3:
        return 0.0
    gaps = sorted(b - a for a, b in zip(stamps, stamps[1:], strict=False))
    return 1e9 / gaps[len(gaps) // 2]


def bag_samples(bag) -> dict[str, list]:
    """topic -> [(receive time s, message)] of a bag read by ``graph.read_bag``: the samples a probe collects
    (a realtime bag's log times are wall-clock receive times)."""
    return {topic: [(t * 1e-9, m) for t, m in rows] for topic, rows in bag.items()}


def check_rates(received, nominal: float, min_fraction: float) -> tuple[list[str], dict[str, float]]:
    problems, rates = [], {}
    for name in (topics.MEASURED_POSE, topics.COIL_CURRENTS):
        r = rate(received.get(name, []), 5.0)
        rates[name] = r
        if r < min_fraction * nominal:
            problems.append(f'{name}: {r:.0f} msg/s; expected about {nominal:g} (at least {min_fraction:.0%})')
    return problems, rates


def check_units_frames(received, limit: float, equilibrium) -> list[str]:
    problems = []
    for _, m in received.get(topics.MEASURED_POSE, [])[-200:]:
        p, o = m.pose.pose.position, m.pose.pose.orientation
        if m.header.frame_id != topics.RIG_FRAME:
            problems.append(f'{topics.MEASURED_POSE}: frame_id {m.header.frame_id!r}; expected '
                            f'{topics.RIG_FRAME!r}')
            break
        if abs(math.sqrt(o.x ** 2 + o.y ** 2 + o.z ** 2 + o.w ** 2) - 1) > 1e-6:
            problems.append(f'{topics.MEASURED_POSE}: non-unit quaternion')
            break
        # metres: inside the rig (the test section is ~0.5 m across), whether or not the model is held (a rig may
        # lose it on a loaded machine; millimetres would put a held model at z = -40)
        if not (abs(p.z - equilibrium[2]) < 0.1 and max(abs(p.x), abs(p.y)) < 0.5):
            problems.append(f'{topics.MEASURED_POSE}: position {p.x, p.y, p.z} is not metres inside the rig '
                            f'(equilibrium {equilibrium[:3]})')
            break
        cov = np.array(m.pose.covariance).reshape(6, 6)
        if not (np.all(np.diag(cov) > 0) and np.all(np.diag(cov) < 1e-6)):
            problems.append(f'{topics.MEASURED_POSE}: covariance diagonal {np.diag(cov)} is not m^2 / rad^2 '
                            f'of a um-level sensor')
            break
    for _, m in received.get(topics.COIL_CURRENTS, [])[-200:]:
        if list(m.name) != list(topics.COIL_NAMES) or len(m.effort) != 8:
            problems.append(f'{topics.COIL_CURRENTS}: names {list(m.name)}; expected {topics.COIL_NAMES}')
            break
        if not all(math.isfinite(v) and abs(v) <= limit + 1e-9 for v in m.effort):
            problems.append(f'{topics.COIL_CURRENTS}: effort {list(m.effort)} outside +-{limit} A')
            break
    return problems


def check_diagnostics(received, node_names) -> list[str]:
    seen = {s.name.split(':')[0] for _, m in received.get(topics.DIAGNOSTICS, []) for s in m.status}
    return [f'/diagnostics: nothing from {n}' for n in node_names if n not in seen]


def check_watchdog(received, t_kill: float, zero: float = 1e-3) -> tuple[list[str], float | None]:
    """After the controller was killed at ``t_kill`` the actual currents must reach zero; returns the delay."""
    after = [(t, m) for t, m in received.get(topics.COIL_CURRENTS, []) if t > t_kill]
    for t, m in after:
        if max(abs(v) for v in m.effort) < zero:
            return [], t - t_kill
    last = max(abs(v) for v in after[-1][1].effort) if after else float('nan')
    return [f'{topics.COIL_CURRENTS}: not below {zero} A after the controller died ({len(after)} messages, '
            f'last max |i| {last:.4g} A)'], None
