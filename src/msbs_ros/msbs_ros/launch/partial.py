"""Part of the graph on this host (``msbs launch --only``) and discovery beyond it (``--discovery``, ``--peer``).

A partial launch runs the named nodes with every other option meaning what it means for a whole launch; the
nodes of the other part run on another launch (another host, or the same one) in the same ROS domain.  The
periodic topics crossing the cut are watched by :mod:`msbs_ros.launch.peer_watch`.
"""
from __future__ import annotations

import ipaddress

from msbs_core.errors import ConfigError

from msbs_ros import topics

RECORDER = 'recorder'
#: what ``--only`` names (``rig`` stands for the rig's three nodes)
ONLY_NAMES = (topics.PLANT, topics.LASER_SENSOR, topics.AMPLIFIER, topics.CONTROLLER, topics.EXPERIMENT_DRIVER,
              RECORDER)
RIG_PARTS = (topics.PLANT, topics.LASER_SENSOR, topics.AMPLIFIER)
PEER_WATCH = 'peer_watch'
#: the driver's run id when its plant runs on another launch and no --run-id is shared: any plant's ready
ANY_PLANT = 'any'
#: --discovery -> ROS_AUTOMATIC_DISCOVERY_RANGE (ROS 2 Jazzy)
DISCOVERY = {'localhost': 'LOCALHOST', 'subnet': 'SUBNET'}


def parse_only(text: str | None) -> frozenset[str] | None:
    """``--only`` text ('rig,controller') -> the node names; None: the whole graph.  ConfigError on a bad name."""
    if text is None:
        return None
    names: set[str] = set()
    for part in (p.strip() for p in str(text).split(',')):
        if part == 'rig':
            names.update(RIG_PARTS)
        elif part in ONLY_NAMES:
            names.add(part)
        else:
            raise ConfigError('--only', 'only', f'{part!r} is not a node of the graph',
                              f'a comma list of {", ".join(ONLY_NAMES)} (rig = plant,laser_sensor,amplifier)')
    return frozenset(names)


def watched_topics(local: frozenset[str]) -> list[str]:
    """'TOPIC=TYPE' of the periodic topics published by a node not in ``local`` and read by one in it (the
    recorder reads every one): what the peer watch listens to.  Topics published only while subscribed or only
    in some periods are left out (their silence says nothing)."""
    out = []
    for t in topics.TOPICS:
        periodic = t.qos == 'stream' and 'while subscribed' not in t.rate and 'lockstep only' not in t.rate
        readers = set(t.subscribers) | ({RECORDER} if RECORDER in local else set())
        if periodic and t.publisher not in local and readers & local:
            out.append(f'{t.name}={t.type}')
    return out


def check_peer(address: str) -> str:
    """A ``--peer`` value: an IP address or a host name (what ROS_STATIC_PEERS takes); ConfigError otherwise."""
    text = str(address).strip()
    try:
        ipaddress.ip_address(text)
        return text
    except ValueError:
        pass
    labels = text.rstrip('.').split('.')
    if text and len(text) <= 253 and all(lb and len(lb) <= 63 and lb.replace('-', '').isalnum()
                                         and not lb.startswith('-') for lb in labels):
        return text
    raise ConfigError('--peer', 'peer', f'{text[:60]!r} is not an address', 'an IP address or a host name')


def discovery_env(discovery: str, peers: tuple[str, ...]) -> dict[str, str]:
    """ROS_AUTOMATIC_DISCOVERY_RANGE (and ROS_STATIC_PEERS when peers are given) of ``--discovery``/``--peer``."""
    if discovery not in DISCOVERY:
        raise ConfigError('--discovery', 'discovery', f'{discovery!r} unknown', ' or '.join(DISCOVERY))
    env = {'ROS_AUTOMATIC_DISCOVERY_RANGE': DISCOVERY[discovery]}
    if peers:
        env['ROS_STATIC_PEERS'] = ';'.join(check_peer(p) for p in peers)
    return env


def check_partial(options) -> None:
    """Refuse bad --only/--run-id/--peer-timeout/--discovery/--peer values (ConfigError naming the option)."""
    import math
    import re

    t = options.peer_timeout
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t) or not 0.1 <= t <= 3600:
        raise ConfigError('--peer-timeout', 'peer_timeout', f'{t!r} is out of range', 'seconds in [0.1, 3600]')
    if options.run_id is not None and (not re.fullmatch(r'[A-Za-z0-9_-]{1,64}', str(options.run_id))
                                       or options.run_id == ANY_PLANT):
        raise ConfigError('--run-id', 'run_id', f'{str(options.run_id)[:70]!r} is not a run id',
                          f'1-64 letters, digits, _ or - (not {ANY_PLANT!r})')
    discovery_env(options.discovery, tuple(options.peers))
    if options.device_host is not None:
        try:
            ipaddress.ip_address(str(options.device_host))
        except ValueError:
            raise ConfigError('--device-host', 'device_host', f'{str(options.device_host)[:60]!r} is not an IP '
                              'address', 'the device\'s IP address') from None
        if (options.rig or '') != 'device':
            raise ConfigError('--device-host', 'device_host', 'is for the device link', '--rig device')
    if options.only is not None and not options.only:
        raise ConfigError('--only', 'only', 'names no node', f'a comma list of {", ".join(ONLY_NAMES)}')
