"""The launch's lifecycle manager: drives a managed node (the rig node) through its start-up transitions.

``python -m msbs_ros.launch.lifecycle_manager --node /rig [--timeout S] configure activate``: waits for the node's
``change_state`` service, triggers each transition in order through the standard ``lifecycle_msgs`` services (as
nav2's lifecycle manager and launch_ros' lifecycle events do), prints one line per transition and exits 0; a
transition refused or a node that never answers ends it with exit code 1 and one line naming the node, the
transition and the state it stays in, so the launch stops.  The node's own shutdown (deactivate, cleanup, on
SIGINT or SIGTERM) needs no manager.

``--peers-of PUB_TOPIC SUB_TOPIC`` (the launch gives the rig's command and measurement topics): before
``activate``, wait up to ``--peers-wait`` s until the graph shows a publisher on the first and a subscriber on the
second (the controller), as nav2's manager brings a system up in order: an active rig whose controller is not
matched yet runs its periods without commands (holding its currents), and an experiment timed from its first
period would run uncontrolled.  A controller that does not appear in time is reported on one line and the node
is activated anyway (a controller may join later; the rig holds its currents until the first command).
"""
from __future__ import annotations

import argparse
import sys
import time

from msbs_ros.clients.lifecycle import TRANSITIONS

#: exit code of a manager whose node refused a transition or never answered
EXIT_TRANSITION_FAILED = 1
#: s the manager waits after a refused transition before it exits: a node that ends on the failure
#: (``exit_on_error``) is then seen first by the launch, whose exit code is the node's
FAILED_LINGER = 1.0


def wait_for_peers(client, topics: tuple[str, str], wait: float, say) -> bool:
    """Spin until the graph has a publisher on ``topics[0]`` and a subscriber on ``topics[1]`` (at most ``wait``
    s); whether they came.  Graph queries only: the manager joins neither topic."""
    pub, sub = topics
    deadline = time.monotonic() + wait
    while time.monotonic() < deadline:
        if client.count_publishers(pub) and client.count_subscribers(sub):
            return True
        time.sleep(0.05)  # the middleware keeps the graph up to date without spinning
    say(f'lifecycle_manager: no controller after {wait:g} s (publisher on {pub}: {client.count_publishers(pub)}, '
        f'subscriber on {sub}: {client.count_subscribers(sub)}): activating anyway; the rig holds its currents '
        'until the first command')
    return False


def drive(node: str, transitions: list[str], timeout: float, say=print, peers: tuple[str, str] | None = None,
          peers_wait: float = 30.0) -> int:
    """Trigger ``transitions`` on ``node`` in order (with ``peers``: ``activate`` once they are in the graph, see
    the module docstring); 0, or :data:`EXIT_TRANSITION_FAILED` after the one line."""
    import rclpy

    from msbs_ros import transport
    from msbs_ros.clients.lifecycle import change_state, get_state, node_fqn
    from msbs_ros.clients.services import ServiceError

    node = node_fqn(node)
    transport.configure()
    context = rclpy.Context()
    rclpy.init(context=context)
    client = rclpy.create_node('msbs_lifecycle_manager', context=context, start_parameter_services=False)
    deadline = time.monotonic() + timeout
    try:
        for transition in transitions:
            if transition == 'activate' and peers is not None and wait_for_peers(client, peers, peers_wait, say):
                say(f'lifecycle_manager: {node}: controller matched ({peers[0]}, {peers[1]})')
            left = max(0.1, deadline - time.monotonic())
            try:
                if not change_state(node, transition, left, client_node=client):
                    try:
                        state = f'it is {get_state(node, 2.0)}'
                    except ServiceError:
                        state = 'it has ended'
                    say(f'lifecycle_manager: error: {node} refused {transition} ({state}; its log says why)')
                    time.sleep(FAILED_LINGER)  # a node that ends on the failure: its exit code is the launch's
                    return EXIT_TRANSITION_FAILED
            except ServiceError as exc:
                say(f'lifecycle_manager: error: {node}: {transition}: {exc}')
                return EXIT_TRANSITION_FAILED
            say(f'lifecycle_manager: {node}: {transition} done')
        return 0
    finally:
        client.destroy_node()
        rclpy.try_shutdown(context=context)


def main(argv=None) -> int:
    from msbs_ros.process import tie_to_launcher

    tie_to_launcher()
    ap = argparse.ArgumentParser(prog='lifecycle_manager', description=__doc__.split('\n\n')[0])
    ap.add_argument('--node', required=True, help='fully qualified name of the managed node')
    ap.add_argument('--timeout', type=float, default=60.0, help='s for all the transitions together')
    ap.add_argument('--peers-of', nargs=2, metavar=('PUB_TOPIC', 'SUB_TOPIC'),
                    help='activate once the graph has a publisher on PUB_TOPIC and a subscriber on SUB_TOPIC')
    ap.add_argument('--peers-wait', type=float, default=30.0, help='s to wait for them before activating anyway')
    ap.add_argument('transitions', nargs='+', choices=TRANSITIONS)
    a = ap.parse_args(sys.argv[1:] if argv is None else argv)
    return drive(a.node, a.transitions, a.timeout, lambda line: print(line, flush=True),
                 tuple(a.peers_of) if a.peers_of else None, a.peers_wait)


if __name__ == '__main__':
    raise SystemExit(main())
