"""``msbs sim-ctl pause|resume|step [N]|reset``: the plant's simulation controls from the command line.

Services (std_srvs) of the plant: ``/msbs/plant/pause`` (SetBool), ``/msbs/plant/step`` (Trigger, runs the plant
parameter ``step_periods`` periods; ``step N`` sets it first through ``/plant/set_parameters``),
``/msbs/plant/reset`` (Trigger, answers once every node has reset).  Exit 0 when the plant did it, 1 when it
refused or the reset was incomplete (the reason printed), 3 when no plant answered.
"""
from __future__ import annotations

import argparse

from msbs_core.cli import args as cli_args

from msbs_ros import topics

__all__ = ['register']


def _sim_ctl(args: argparse.Namespace) -> int:
    from std_srvs.srv import SetBool, Trigger

    from msbs_ros.clients.services import ServiceError, call_many, parameter_request

    if args.verb in ('pause', 'resume'):
        calls = [(topics.PAUSE, SetBool, SetBool.Request(data=args.verb == 'pause'))]
    elif args.verb == 'step':
        from rcl_interfaces.srv import SetParameters

        calls = [(f'/{topics.PLANT}/set_parameters', SetParameters, parameter_request({'step_periods': args.n})),
                 (topics.STEP, Trigger, Trigger.Request())]
    elif args.verb == 'reset':
        calls = [(topics.RESET, Trigger, Trigger.Request())]
    else:  # pragma: no cover - argparse refuses other verbs
        raise AssertionError(args.verb)
    try:
        responses = call_many(calls, args.timeout, args.domain_id)
    except ServiceError as exc:
        print(f'msbs sim-ctl: error: {exc}')
        return 3
    if args.verb == 'step':
        result = responses[0].results[0]
        if not result.successful:
            print(f'msbs sim-ctl: plant refused step_periods = {args.n}: {result.reason}')
            return 1
    last = responses[-1]
    print(last.message)
    return 0 if last.success else 1


def register(subparsers) -> None:
    p = subparsers.add_parser('sim-ctl', help='pause, resume, step or reset the running simulation (the plant\'s '
                              'services)',
                              description='Call the plant\'s simulation-control services (std_srvs) on the graph of '
                              'ROS_DOMAIN_ID (or --domain-id).')
    p.add_argument('verb', choices=('pause', 'resume', 'step', 'reset'))
    p.add_argument('n', nargs='?', type=cli_args.integer(1, 10_000_000), default=1, metavar='N',
                   help='step: periods to run (default 1)')
    p.add_argument('--domain-id', type=cli_args.integer(0, 232), default=None, metavar='N',
                   help='ROS_DOMAIN_ID of the graph (default: $ROS_DOMAIN_ID or 0)')
    p.add_argument('--timeout', type=cli_args.number(0.1, 600.0, 's'), default=10.0, metavar='S',
                   help='give up after this long (discovery of the plant may take seconds on a loaded machine)')
    p.set_defaults(func=_sim_ctl)
