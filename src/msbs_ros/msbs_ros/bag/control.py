"""``msbs bag ctl NODE ACTION [VALUE]``: the player's and the recorder's services, called by name.

Services (rosbag2's names, std types since ``rosbag2_interfaces`` is not available here): ``~/pause``,
``~/resume``, ``~/is_paused``, ``~/play_next`` and ``~/split_bagfile`` are ``std_srvs/srv/Trigger`` (``success``
is rosbag2's boolean answer; ``is_paused`` answers in ``success``); the play rate is the player's ``rate``
parameter, set through ``rcl_interfaces/srv/SetParameters`` (rosbag2's ``~/set_rate`` takes a float, which no
std service type carries).
"""
from __future__ import annotations

import sys

from msbs_ros.bag.errors import BagError
from msbs_ros.clients.services import call, service_name

__all__ = ['ACTIONS', 'TRIGGER', 'run_verb', 'set_rate']

TRIGGER = 'std_srvs/srv/Trigger'

#: action -> (service relative to the node, help)
ACTIONS = {
    'pause': ('pause', 'pause playing or recording'),
    'resume': ('resume', 'resume playing or recording'),
    'is-paused': ('is_paused', 'print paused or running'),
    'play-next': ('play_next', 'player, paused: publish the next message now'),
    'split': ('split_bagfile', 'recorder: close the current file, continue in a new one'),
    'set-rate': ('set_parameters', 'player: set the rate factor (VALUE > 0)'),
}


def set_rate(node: str, rate: float, timeout: float = 10.0, domain_id: int | None = None) -> tuple[bool, str]:
    """Set the player's ``rate`` parameter; (accepted, reason)."""
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    request = SetParameters.Request()
    request.parameters = [Parameter(name='rate', value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                                      double_value=float(rate)))]
    response = call(service_name(node, 'set_parameters'), SetParameters, request, timeout, domain_id=domain_id)
    result = response.results[0]
    return bool(result.successful), result.reason


def run_verb(node: str, action: str, value: float | None, timeout: float, domain_id: int | None = None) -> int:
    """Run one ``msbs bag ctl`` action on the graph of ``domain_id`` (None: ``$ROS_DOMAIN_ID`` or 0); prints the
    answer; 0 if the node accepted it, 1 if it refused."""
    if action == 'set-rate':
        if value is None or not value > 0 or value != value or value == float('inf'):
            raise BagError('msbs bag ctl set-rate', f'needs a finite rate > 0, got {value}')
        ok, reason = set_rate(node, value, timeout, domain_id)
        print(f'rate {value:g}' if ok else f'refused: {reason}')
        return 0 if ok else 1
    if value is not None:
        raise BagError(f'msbs bag ctl {action}', 'takes no value')
    response = call(service_name(node, ACTIONS[action][0]), TRIGGER, None, timeout, domain_id=domain_id)
    if action == 'is-paused':
        print('paused' if response.success else 'running')
        return 0
    print(response.message or ('done' if response.success else 'refused'), file=sys.stdout)
    return 0 if response.success else 1
