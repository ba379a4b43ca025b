"""In-process hand-over of the chain's messages between nodes composed in one process; the sampled copies.

What rclcpp's intra-process communication does, for the chain topics of the graph's nodes: when the publisher
and a subscription of a chain topic live in the same process (the ``composed`` and ``single`` topologies), the
message object is handed to the subscription's callback through a queue in the process, never serialised, sent
and taken back through DDS.  The subscription's DDS reader is removed at :meth:`LocalBus.bind`, so the
middleware does not deliver a second copy; the publisher still publishes to DDS in lockstep (its transient-local
history keeps every period for an observer that matches late: the experiment driver's result and the bag must
hold every period) and in realtime only while a subscription outside the process is matched.

The queue keeps the chain's QoS: lockstep keeps every message in order; realtime keeps the newest
:data:`~msbs_ros.qos.REALTIME_DEPTH` per subscription (latest value: an older message is superseded).  Delivery
runs in the spin loop (:meth:`LocalBus.deliver`), never inside ``publish``, so a chain of local hops cannot
recurse and the executor's own events (timers, services, DDS messages) get their turn between rounds.

A chain publisher may also publish every n-th message on the topic's sampled copy (:func:`msbs_ros.topics.sampled`,
display rate, best effort), so a viewer (the scene, the live view) reads a few tens of messages a second instead
of costing the chain a delivery per period.

A node that is not spun by :func:`~msbs_ros.nodes.base.run_nodes` (no :meth:`LocalBus.bind`) keeps its DDS readers: the
chain endpoints then behave exactly like rclpy's.  Introspection: a chain subscription served in process is not
a DDS subscription, so ``ros2 topic info`` lists its node only on the topics it publishes; the nodes'
/diagnostics say ``in-process inputs``.
"""
from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable
from typing import Any

from msbs_ros import qos


class ChainPublisher:
    """A publisher of a chain topic: rclpy's, plus the subscriptions of the same process it hands messages to.

    ``template``: builds a fresh message of the topic; with it, :meth:`loan` hands out a message to fill and
    publish that no queued hand-over still holds (what rclcpp's loaned messages are for: refilling one message
    per period is cheap, building one is not, and a message handed over in process must not change while it
    waits in the queue)."""

    def __init__(self, publisher: Any, lockstep: bool, template: Callable[[], Any] | None = None,
                 sampled: Any | None = None, sample_every: int = 1) -> None:
        self.dds = publisher
        self.topic_name: str = publisher.topic_name
        self._lockstep = lockstep
        self._local: list[ChainSubscription] = []
        self._bus: LocalBus | None = None
        self._template = template
        self._pool: list[Any] = [template()] if template is not None else []
        self.sampled = sampled  #: rclpy publisher of the topic's sampled copy (topics.sampled), or None
        self._every = max(1, int(sample_every))
        self._since_sample = self._every - 1  #: the first message is a sample

    def wanted(self) -> bool:
        """Whether anyone takes the messages: a subscription in process, over DDS, or on the sampled copy."""
        return bool(self._local) or self.dds.get_subscription_count() > 0 or (
            self.sampled is not None and self.sampled.get_subscription_count() > 0)

    def loan(self) -> Any:
        """A message of the topic to fill and :meth:`publish` (one no queued hand-over still holds)."""
        bus = self._bus
        for msg in self._pool:
            if bus is None or not bus.holds(msg):
                return msg
        if self._template is None:
            raise TypeError(f'{self.topic_name}: loan() needs a publisher created with a template')
        msg = self._template()
        self._pool.append(msg)
        return msg

    def publish(self, msg: Any) -> None:
        bus = self._bus
        if bus is None:
            self.dds.publish(msg)
        else:
            if bus.holds(msg):  # it would change under the queued hand-over
                text = (f'{self.topic_name}: a message still queued for its in-process subscribers was published '
                        'again; refill only messages from ChainPublisher.loan()')
                raise RuntimeError(text)
            for sub in self._local:
                bus.offer(sub, msg)
            if self._lockstep or self.dds.get_subscription_count() > 0:
                self.dds.publish(msg)
        if self.sampled is not None:
            self._since_sample += 1
            if self._since_sample >= self._every:
                self._since_sample = 0
                if self.sampled.get_subscription_count() > 0:
                    self.sampled.publish(msg)  # serialised at once: the message may be refilled after

    def get_subscription_count(self) -> int:
        """Matched subscriptions: those in this process plus the DDS ones."""
        return len(self._local) + self.dds.get_subscription_count()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.dds, name)


class ChainSubscription:
    """A subscription to a chain topic: rclpy's until :meth:`LocalBus.bind` finds the publisher in process."""

    def __init__(self, node: Any, subscription: Any, callback: Callable[[Any], None], lockstep: bool) -> None:
        self.node = node
        self.dds: Any | None = subscription
        self.topic_name: str = subscription.topic_name
        self.callback = callback
        self.depth: int | None = None if lockstep else qos.REALTIME_DEPTH
        self.local_publishers = 0
        self.queued = 0  #: messages of this subscription in the bus's queue
        self.superseded = 0  #: messages a newer one overtook in the queue (realtime)

    def get_publisher_count(self) -> int:
        """Matched publishers: those in this process plus the DDS ones."""
        return self.local_publishers + (self.dds.get_publisher_count() if self.dds is not None else 0)

    def __getattr__(self, name: str) -> Any:
        dds = self.__dict__.get('dds')
        if dds is None:
            raise AttributeError(name)
        return getattr(dds, name)


class LocalBus:
    """The process's queue of chain messages handed over in process (see the module docstring)."""

    #: rounds of delivery per call of :meth:`deliver` before the executor gets a turn
    ROUNDS = 16

    def __init__(self) -> None:
        self._queue: deque[list[Any]] = deque()  #: [subscription, message, live]
        self._held: dict[int, int] = {}  #: id(message) -> live queue entries holding it
        self.handed_over = 0

    def holds(self, msg: Any) -> bool:
        """Whether a live queue entry still holds the message object ``msg``."""
        return id(msg) in self._held

    def bind(self, nodes: Iterable[Any]) -> dict[str, list[str]]:
        """Connect the chain endpoints of ``nodes`` (each node's ``chain_publishers`` and ``chain_subscriptions``)
        by resolved topic name; a subscription with its publisher in process loses its DDS reader.  Returns (and
        sets as every node's ``in_process``) the topics handed over in process -> their subscribing nodes."""
        nodes = list(nodes)
        publishers: dict[str, list[ChainPublisher]] = {}
        for node in nodes:
            for pub in node.chain_publishers:
                publishers.setdefault(pub.topic_name, []).append(pub)
        bound: dict[str, list[str]] = {}
        for node in nodes:
            for sub in node.chain_subscriptions:
                pubs = publishers.get(sub.topic_name, [])
                if not pubs:
                    continue
                for pub in pubs:
                    pub._local.append(sub)
                    pub._bus = self
                sub.local_publishers = len(pubs)
                if sub.dds is not None:
                    node.destroy_subscription(sub.dds)
                    sub.dds = None
                bound.setdefault(sub.topic_name, []).append(node.get_name())
        for node in nodes:
            node.in_process = bound
        return bound

    def offer(self, sub: ChainSubscription, msg: Any) -> None:
        """Queue ``msg`` for ``sub``; in realtime the oldest beyond the subscription's depth is superseded."""
        if sub.queued and sub.depth is not None:  # realtime (lockstep keeps every message, in order)
            if sub.queued >= sub.depth:
                for entry in self._queue:
                    if entry[2] and entry[0] is sub:
                        self._drop(entry)
                        break
        self._queue.append([sub, msg, True])
        sub.queued += 1
        self._held[id(msg)] = self._held.get(id(msg), 0) + 1

    def _release(self, entry: list[Any]) -> None:
        key = id(entry[1])
        n = self._held[key] - 1
        if n:
            self._held[key] = n
        else:
            del self._held[key]
        entry[2] = False
        entry[0].queued -= 1

    def _drop(self, entry: list[Any]) -> None:
        self._release(entry)
        entry[0].superseded += 1

    @property
    def pending(self) -> bool:
        return bool(self._queue)

    def deliver(self) -> bool:
        """Run the callbacks of the queued messages, round after round (what a callback publishes goes into the
        next round), at most :data:`ROUNDS`; whether messages are still queued."""
        queue = self._queue
        for _ in range(self.ROUNDS):
            n = len(queue)
            if not n:
                return False
            for _ in range(n):
                entry = queue.popleft()
                if entry[2]:
                    self._release(entry)
                    self.handed_over += 1
                    entry[0].callback(entry[1])
        return bool(queue)
