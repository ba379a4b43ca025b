"""``msbs lifecycle NODE get|set TRANSITION|list``: a managed node's state and transitions, as ``ros2 lifecycle``.

The calls are the standard ``lifecycle_msgs`` services of a managed node (the rig node, ``--rig emulated|device``):
``NODE/get_state``, ``NODE/change_state`` (a transition by label: configure, activate, deactivate, cleanup,
shutdown) and ``NODE/get_available_transitions``.  ``NODE`` is the node's name (``rig``) or its fully qualified
name (``/rig``, ``/ns/rig`` in a namespace).
"""
from __future__ import annotations

import argparse
import sys

from msbs_core.cli import args as cli_args

from msbs_ros.clients.services import ServiceError, call

#: the transitions ``set`` takes by label (rcl_lifecycle's; ``shutdown`` from any primary state)
TRANSITIONS = ('configure', 'activate', 'deactivate', 'cleanup', 'shutdown')


def node_fqn(node: str) -> str:
    """``rig`` -> ``/rig``; a fully qualified name as it is."""
    return node if node.startswith('/') else f'/{node}'


def get_state(node: str, timeout: float = 10.0, domain_id: int | None = None) -> str:
    """The node's state label (unconfigured, inactive, active, finalized or a transition state)."""
    response = call(f'{node_fqn(node)}/get_state', 'lifecycle_msgs/srv/GetState', timeout=timeout,
                    domain_id=domain_id)
    return response.current_state.label


def available_transitions(node: str, timeout: float = 10.0, domain_id: int | None = None) -> list[tuple[str, str]]:
    """(transition label, goal state label) of each transition the node's current state allows."""
    response = call(f'{node_fqn(node)}/get_available_transitions', 'lifecycle_msgs/srv/GetAvailableTransitions',
                    timeout=timeout, domain_id=domain_id)
    return [(t.transition.label, t.goal_state.label) for t in response.available_transitions]


def change_state(node: str, transition: str, timeout: float = 10.0, domain_id: int | None = None,
                 client_node=None) -> bool:
    """Trigger ``transition`` (a label, e.g. 'configure'); whether the node took it (False: the transition is not
    allowed in its state, or its callback failed)."""
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState

    request = ChangeState.Request(transition=Transition(label=transition))
    response = call(f'{node_fqn(node)}/change_state', ChangeState, request, timeout=timeout, domain_id=domain_id,
                    node=client_node)
    return bool(response.success)


def _lifecycle(args: argparse.Namespace) -> int:
    node = node_fqn(args.node)
    try:
        if args.verb == 'get':
            print(get_state(node, args.timeout, args.domain_id))
        elif args.verb == 'list':
            for label, goal in available_transitions(node, args.timeout, args.domain_id):
                print(f'- {label} -> {goal}')
        else:
            if args.transition is None:
                print(f'msbs lifecycle: set needs a transition: one of {", ".join(TRANSITIONS)}', file=sys.stderr)
                return 2
            if not change_state(node, args.transition, args.timeout, args.domain_id):
                state = get_state(node, args.timeout, args.domain_id)
                print(f'msbs lifecycle: {node}: transition {args.transition} failed (the node is {state}; '
                      f'`msbs lifecycle {args.node} list` shows what it allows)', file=sys.stderr)
                return 1
            print('Transitioning successful')
    except ServiceError as exc:
        print(f'msbs lifecycle: {exc}', file=sys.stderr)
        return 1
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser('lifecycle', help='state and transitions of a managed node (like ros2 lifecycle)',
                              description='Get the state of a managed node (the rig node of --rig emulated|device), '
                              'trigger a transition, or list the transitions its state allows.')
    p.add_argument('node', help='node name or fully qualified name (rig, /rig, /NS/rig)')
    p.add_argument('verb', choices=('get', 'set', 'list'))
    p.add_argument('transition', nargs='?', choices=TRANSITIONS, help='set: the transition')
    p.add_argument('--timeout', type=cli_args.number(0.1, 3600.0, 's'), default=10.0, metavar='S',
                   help='wait this long for the service (default 10 s)')
    p.add_argument('--domain-id', type=cli_args.integer(0, 232), default=None, metavar='N',
                   help='ROS_DOMAIN_ID of the graph (default: $ROS_DOMAIN_ID or 0)')
    p.set_defaults(func=_lifecycle)
