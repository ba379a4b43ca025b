"""The plant's start: everything it checks before its first period, within one ``start_timeout``.

The graph matched (the true pose has a reader, the currents a writer), every node of the loop reads /clock (a
node whose /clock reader matches late sees time 0 while the stamps run ahead), no second graph on the domain (a
second plant or amplifier: the node names alone cannot tell, both graphs use the same ones), and, with
``wait_for_driver``, the experiment driver's first command.  A start that fails names the silent or missing
nodes (exit 3), or the other graph (exit 2).
"""
from __future__ import annotations

import time
from collections.abc import Callable

from msbs_ros import topics
from msbs_ros.nodes.base import unmatched
from msbs_ros.process import EXIT_REFUSED, EXIT_START

#: s, start: longest wait for the loop's /clock readers
CLOCK_WAIT = 10.0
#: the nodes whose silence the start error names (besides the plant itself)
START_PEERS = (topics.LASER_SENSOR, topics.CONTROLLER, topics.AMPLIFIER, topics.EXPERIMENT_DRIVER)
#: s without a /diagnostics report (published every second) after which a peer counts as silent
SILENT_AFTER = 2.5
#: s after the plant's creation before its first period, looking for another graph on the domain (a participant on
#: this host is usually discovered well within it); realtime also waits for the loop's first reports, at most
#: DISCOVERY_WINDOW after the creation
PRESTART_WINDOW = 0.5
#: s the run goes on watching for a second plant after its start (discovery may take seconds on a loaded machine):
#: one found then ends the run with exit 2 as one found before it would
DISCOVERY_WINDOW = 3.0
#: s between two looks for another graph during the window (a graph query costs ~0.1 ms)
WATCH_EVERY = 0.05


class StartChecks:
    """The start checks of ``node`` (a :class:`~msbs_ros.nodes.plant.PlantNode`, created at monotonic
    ``created``): :meth:`run` before the first period; :meth:`silent_nodes` for any start error."""

    def __init__(self, node, created: float) -> None:
        self.node = node
        self.created = created
        self.watch_until: float | None = None  #: monotonic end of the watch for another graph (None: over)
        self._next_look = 0.0

    def run(self, executor, stopped: Callable[[], bool]) -> bool:
        """Wait for the graph (see the module docstring); True to start, False after ``node.fail``."""
        node = self.node
        timeout = node.params['start_timeout']
        deadline = time.monotonic() + timeout
        endpoints = [node.out.pose_pub, node.currents_sub]
        if not node.wait_matched(endpoints, timeout, executor, stopped):
            node.fail(EXIT_START, f'start: the graph did not match within {timeout:g} s: still unmatched '
                      f'{unmatched(endpoints)}{self.silent_nodes()}')
            return False
        self.wait_clock_readers(executor, min(max(0.0, deadline - time.monotonic()), CLOCK_WAIT), stopped)
        # another graph found now refuses the start; one discovered later still ends the run in its first seconds
        # (the watch below), having run on its own run id's messages only (the currents are tagged with it)
        until = max(self.created + PRESTART_WINDOW, time.monotonic() + 0.2)
        # realtime: also until the loop's nodes are through their own start (each has reported once on
        # /diagnostics): periods run earlier miss deadlines to their start-up work, not to the machine, and the
        # preflight reads the sensor's latency and the amplifier's delay from those reports
        settled = self.created + DISCOVERY_WINDOW
        while not self.other_graph() and not stopped():
            now = time.monotonic()
            if now >= settled or (now >= until and (node.lockstep or self.peers_reported())):
                break
            executor.spin_once(timeout_sec=0.05)
        # and on during the first periods, for a second plant found later still
        self.watch_until = time.monotonic() + DISCOVERY_WINDOW
        if not self.watch():
            return False
        node.out.ready(node.params['run_id'])
        if node.params['wait_for_driver']:
            while node.wrench_commands == 0 and time.monotonic() < deadline and node.exit_code is None \
                    and not stopped():
                executor.spin_once(timeout_sec=0.02)
            if node.wrench_commands == 0 and not stopped():
                node.fail(EXIT_START, f'start: no first period within {timeout:g} s: no command of the experiment '
                          f'driver on {topics.EXTERNAL_WRENCH}{self.silent_nodes()}')
                return False
        return not stopped()

    def watch(self) -> bool:
        """Another graph on the domain?  Looked for at the start and, from the poll, until ``watch_until`` (the
        discovery window after the plant's creation, at least 1 s after the match), so the start does not wait
        for it; False after ``node.fail`` (exit 2)."""
        now = time.monotonic()
        if self.watch_until is None or now < self._next_look:
            return True
        self._next_look = now + WATCH_EVERY
        # once running, only a second plant (true pose, /clock) is another graph: a stray publisher of currents
        # that shows up mid-run is named by the guards and not believed, not taken for a graph
        other = self.other_graph(topics.TRUE_POSE, topics.CLOCK) if self.node.started else self.other_graph()
        if other:
            self.node.fail(EXIT_REFUSED, f'another graph runs on this ROS domain ({other}); refusing to run: use '
                           'another --domain-id')
            self.watch_until = None
            return False
        if now >= self.watch_until:
            self.watch_until = None
        return True

    def peers_reported(self) -> bool:
        """Every node of the loop has published a /diagnostics report (the plant's ``peers``)."""
        return all(name in self.node.peers for name in (topics.LASER_SENSOR, topics.CONTROLLER, topics.AMPLIFIER))

    def silent_nodes(self) -> str:
        """'; controller: not on the graph; laser_sensor: silent on /diagnostics for 6.2 s' for the start error:
        each node of the loop (and the driver) that is missing, or whose reports stopped (a stopped process)."""
        node = self.node
        now = time.monotonic()
        found = {i.node_name for t in (topics.MEASURED_POSE, topics.CURRENT_COMMAND, topics.COIL_CURRENTS,
                                       topics.SETPOINT, topics.EXTERNAL_WRENCH)
                 for i in (*node.get_publishers_info_by_topic(t), *node.get_subscriptions_info_by_topic(t))}
        wanted = [n for n in START_PEERS if n != topics.EXPERIMENT_DRIVER or node.params['wait_for_driver']]
        said = []
        for name in wanted:
            seen = node.peers.get(name)
            if seen is not None and now - seen[0] > SILENT_AFTER:
                said.append(f'{name}: silent on {topics.DIAGNOSTICS} for {now - seen[0]:.1f} s (stopped?)')
            elif seen is None and name not in found and (name != topics.PLANT):
                said.append(f'{name}: not on the graph')
            elif seen is None and now - self.created > SILENT_AFTER:
                said.append(f'{name}: no report on {topics.DIAGNOSTICS} yet')
        return ('; ' + '; '.join(said)) if said else ''

    def other_graph(self, *names: str) -> str:
        """Who of another graph is on this domain: a second publisher of the true pose, /clock or the currents
        (or of ``names``); '' if none."""
        for topic in names or (topics.TRUE_POSE, topics.CLOCK, topics.COIL_CURRENTS):
            infos = self.node.get_publishers_info_by_topic(topic)
            if len(infos) > 1:
                names = ', '.join(sorted({f'{i.node_namespace.rstrip("/")}/{i.node_name}' for i in infos}))
                return f'{len(infos)} publishers of {topic}: {names}'
        return ''

    def clock_readers_ready(self) -> bool:
        """Every node of the loop (found on the loop's topics, or served in process) has a /clock reader, and the
        plant's /clock publisher matched them all."""
        node = self.node
        loop = set()
        for topic in (topics.MEASURED_POSE, topics.CURRENT_COMMAND):
            for info in (*node.get_publishers_info_by_topic(topic), *node.get_subscriptions_info_by_topic(topic)):
                loop.add((info.node_namespace, info.node_name))
        for info in node.get_publishers_info_by_topic(topics.COIL_CURRENTS):
            loop.add((info.node_namespace, info.node_name))
        local = node.in_process.get(node.resolved(topics.MEASURED_POSE), [])  # readers served in this process
        loop.update((node.get_namespace(), name) for name in local)
        clock = {(i.node_namespace, i.node_name) for i in node.get_subscriptions_info_by_topic(topics.CLOCK)}
        has_controller = bool(local or node.get_subscriptions_info_by_topic(topics.MEASURED_POSE))
        return has_controller and loop <= clock and node.out.clock_pub.get_subscription_count() >= len(clock)

    def wait_clock_readers(self, executor, timeout: float, stopped: Callable[[], bool]) -> None:
        """Wait (at most ``timeout``) until :meth:`clock_readers_ready`; a warning if never."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not stopped() and self.node.exit_code is None:
            if self.clock_readers_ready():
                return
            executor.spin_once(timeout_sec=0.02)
        if not self.clock_readers_ready():
            self.node.get_logger().warning(f'start: not every node of the loop has matched {topics.CLOCK} after '
                                           f'{timeout:g} s; starting anyway')
