"""The reset protocol: the simulation back to t = 0 across the graph, answered once every node has reset.

The plant's reset service (:data:`topics.RESET`) holds the run (as paused), resets the plant, publishes the new
epoch and waits until every node with a publisher on the ack topic acknowledged it; then the plant publishes the
state and /clock of t = 0 and runs (or stays paused) as before.  The service answers then, or fails at
``reset_timeout`` naming the silent nodes.  A chain node that takes no part in resets (no ack publisher) makes
the request fail at once, with nothing changed.

rclpy's EventsExecutor runs no coroutine callbacks, so the service cannot await the acknowledgements: the one
place that defers an answer is :func:`answer_later`, which wraps the service's ``send_response`` (the response
goes out later with the request's header).
"""
from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

from std_msgs.msg import UInt32
from std_srvs.srv import Trigger

from msbs_ros import qos, topics
from msbs_ros.diagnostics import ERROR
from msbs_ros.nodes.base import UNKNOWN_NODE

#: what a service callback returns when it answers later (see :func:`answer_later`)
LATER = object()


@dataclass
class ResetInProgress:
    """A reset waiting for its acknowledgements: the nodes (fully qualified names) that must acknowledge ``epoch``
    before ``deadline`` (monotonic s), the pause state to return to, and the service's deferred answer."""

    epoch: int
    required: frozenset[str]
    deadline: float
    was_paused: bool
    acked: set[str] = field(default_factory=set)
    reply: Callable[[Trigger.Response], None] | None = None


def answer_later(service, pending: Callable[[], ResetInProgress | None]) -> None:
    """Let ``service``'s callback return :data:`LATER` and answer through ``pending().reply`` later."""
    send = service.send_response

    def send_response(response, header) -> None:
        if response is not LATER:
            send(response, header)
        elif pending() is not None:
            pending().reply = lambda r: send(r, header)
    service.send_response = send_response


def node_names(infos) -> set[str]:
    """'namespace/name' of the endpoints' nodes (those whose names discovery has not brought yet left out)."""
    return {f'{i.node_namespace.rstrip("/")}/{i.node_name}' for i in infos if i.node_name != UNKNOWN_NODE}


class ResetProtocol:
    """The reset service of ``plant`` (a :class:`~msbs_ros.nodes.plant.PlantNode`: its ``controls`` hold the
    run; it provides ``reset_state(epoch)``, ``resume_after_reset(was_paused)``, ``mark_progress()`` and
    ``publish_state()``); ``chain_topics`` and ``chain_nodes``: whose publishers must take part."""

    def __init__(self, plant, service, chain_topics, chain_nodes) -> None:
        self.plant = plant
        self.chain_topics, self.chain_nodes = tuple(chain_topics), tuple(chain_nodes)
        self.pending: ResetInProgress | None = None
        self.last_answer: Trigger.Response | None = None
        self.epoch_pub = plant.create_publisher(UInt32, topics.PLANT_EPOCH, qos.EVENTS)
        answer_later(service, lambda: self.pending)

    def busy(self) -> str:
        """'' or why a pause or a step must wait: a reset in progress."""
        return '' if self.pending is None else (f'a reset to epoch {self.pending.epoch} is in progress: try again '
                                                f'once it is done')

    def request(self, response: Trigger.Response):
        """The service callback: refuse at once (response) or start the reset (:data:`LATER`)."""
        plant = self.plant
        response.success = False
        if not plant.started:
            response.message = 'the simulation has not started yet: nothing to reset'
            return response
        if self.pending is not None:
            response.message = f'a reset to epoch {self.pending.epoch} is in progress'
            return response
        chain = node_names(i for t in self.chain_topics for i in plant.get_publishers_info_by_topic(t)
                           if i.node_name in self.chain_nodes)
        ackers = frozenset(node_names(plant.get_publishers_info_by_topic(topics.RESET_ACK)))
        missing = sorted(chain - ackers)
        if missing:
            response.message = (f'cannot reset: {", ".join(missing)} on the chain takes no part in resets (no '
                                f'publisher on {topics.RESET_ACK}); nothing was changed')
            return response
        was_paused = plant.controls.hold()
        epoch = plant.epoch + 1
        plant.reset_state(epoch)
        self.pending = ResetInProgress(epoch, ackers, time.monotonic() + plant.params['reset_timeout'], was_paused)
        self.epoch_pub.publish(UInt32(data=epoch))
        plant.get_logger().info(f'reset to t = 0 (epoch {epoch}): waiting for {", ".join(sorted(ackers)) or "nobody"}')
        if not ackers:
            self._finish()
            return self.last_answer
        return LATER

    def on_ack(self, msg) -> None:
        r = self.pending
        if r is None or msg.value != str(r.epoch) or msg.key not in r.required:
            return
        r.acked.add(msg.key)
        if r.acked >= r.required:
            self._finish()

    def _finish(self) -> None:
        r, self.pending = self.pending, None
        state = self.plant.resume_after_reset(r.epoch, r.was_paused)
        who = ', '.join(sorted(r.acked)) or 'no other node'
        self._answer(r, True, f'reset to t = 0.000000 s (epoch {r.epoch}, period 0), acknowledged by {who}; {state}')

    def poll(self) -> float:
        """While a reset waits: seconds to the next look; at ``reset_timeout`` the failure answer."""
        r = self.pending
        plant = self.plant
        now = time.monotonic()
        plant.mark_progress()  # waiting for the acknowledgements is no stall
        if now < r.deadline:
            return min(0.01, r.deadline - now)
        self.pending = None
        silent = ', '.join(sorted(r.required - r.acked))
        message = (f'reset to epoch {r.epoch} incomplete: no acknowledgement on {topics.RESET_ACK} from {silent} '
                   f'within {plant.params["reset_timeout"]:g} s; the plant is at t = 0 and paused, the silent nodes '
                   'may not be (reset again or restart the graph)')
        plant.get_logger().error(message)
        plant.health.set_level(ERROR, message)
        plant.publish_state()
        self._answer(r, False, message)
        return 0.1

    def _answer(self, r: ResetInProgress, success: bool, message: str) -> None:
        response = Trigger.Response(success=success, message=message)
        self.last_answer = response
        if r.reply is not None:
            try:
                r.reply(response)
            except Exception as exc:  # noqa: BLE001 - the caller may have gone; the reset stands
                self.plant.get_logger().warning(f'reset answer not delivered: {exc}')

