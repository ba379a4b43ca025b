"""The DDS transport of every msbs process: UDPv4, never Fast DDS's shared memory.

Fast DDS's shared-memory segments (``/dev/shm/fastrtps_*``) outlive a SIGKILLed process.  A new participant
that opens a port a dead one held can spin for ever inside ``rmw_create_node``, and a dead peer stalls its
neighbours' reception (eProsima/Fast-DDS issues 1782 and 5469).  A rig emulator whose nodes are killed on
purpose cannot live with either, so every msbs process leaves shared memory out:

- ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (the launcher's default): rmw_fastrtps would add the
  shared-memory transport whatever else is configured, so the range is handed to the shipped Fast DDS profile
  ``config/fastdds/udp_localhost.xml`` instead (UDPv4 bound to 127.0.0.1, discovery by unicast to 127.0.0.1,
  the same 32 participants per host as rmw's LOCALHOST) and the range set to ``SYSTEM_DEFAULT``, which makes
  rmw_fastrtps leave the transports to the profile.  Nodes of other programs on the LOCALHOST range (SHM and
  UDP) still discover and talk to ours, over UDP.
- ``SUBNET`` or unset: ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4`` (Fast DDS's own switch; honoured on this range).
- LOCALHOST with ``ROS_STATIC_PEERS`` (a partial launch reaching another host): rmw's own transports (the
  loopback profile would cut the other host off; shared memory then serves this host's processes).
- ``MSBS_DDS_TRANSPORT=rmw``, a profile file of the user's own (``FASTRTPS_DEFAULT_PROFILES_FILE``) or the range
  ``OFF``: left as the user set it.

:func:`configure` is called by every entry point before ``rclpy.init``; :func:`process_env` gives the same
change for a child's environment.
"""
from __future__ import annotations

import os
import sys
from collections.abc import Mapping, MutableMapping
from pathlib import Path

from msbs_core.paths import config_dir

#: 'udp' (default): no shared memory; 'rmw': the middleware's own defaults (shared memory included)
TRANSPORT_ENV = 'MSBS_DDS_TRANSPORT'
TRANSPORTS = ('udp', 'rmw')
PROFILE_ENV = 'FASTRTPS_DEFAULT_PROFILES_FILE'
RANGE_ENV = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
PROFILE_NAME = 'udp_localhost.xml'


def profile_file() -> Path | None:
    """The shipped loopback UDP profile: the repository's ``config/fastdds/`` (editable install), else
    ``share/msbs_ros/config/fastdds/`` of the install prefix or of a colcon prefix; None if it is missing."""
    candidates = [config_dir() / 'fastdds' / PROFILE_NAME]
    for prefix in (sys.prefix, *os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)):
        if prefix:
            candidates.append(Path(prefix) / 'share' / 'msbs_ros' / 'config' / 'fastdds' / PROFILE_NAME)
    return next((p for p in candidates if p.is_file()), None)


def process_env(environ: Mapping[str, str]) -> dict[str, str | None]:
    """The variables to change in ``environ`` so that a participant created under it uses no shared memory
    (None: remove the variable; {} when there is nothing to change or the user chose otherwise; the rules are in
    the module docstring)."""
    choice = environ.get(TRANSPORT_ENV, 'udp').strip().lower() or 'udp'
    if choice not in TRANSPORTS:
        print(f'[msbs] {TRANSPORT_ENV}={environ.get(TRANSPORT_ENV)!r} unknown (expected {" or ".join(TRANSPORTS)});'
              ' using udp', file=sys.stderr)
        choice = 'udp'
    chosen = environ.get(PROFILE_ENV)
    ours = profile_file()
    is_ours = bool(chosen) and ours is not None and Path(chosen) == ours
    rng = environ.get(RANGE_ENV, '').strip().upper()
    if not rng and environ.get('ROS_LOCALHOST_ONLY') == '1':
        rng = 'LOCALHOST'
    if choice == 'rmw':  # the middleware's defaults: undo what an msbs parent set
        return {PROFILE_ENV: None, RANGE_ENV: 'LOCALHOST'} if is_ours and rng == 'SYSTEM_DEFAULT' else \
            {PROFILE_ENV: None} if is_ours else {}
    if chosen and not is_ours:
        return {}
    if rng == 'LOCALHOST' and not environ.get('ROS_STATIC_PEERS'):
        if ours is None:
            print(f'[msbs] the Fast DDS profile {PROFILE_NAME} is not installed: this process uses shared '
                  'memory (reinstall msbs_ros)', file=sys.stderr)
            return {}
        want: dict[str, str | None] = {PROFILE_ENV: str(ours), RANGE_ENV: 'SYSTEM_DEFAULT'}
    elif rng == 'SYSTEM_DEFAULT' and is_ours:
        want = {}  # configured already (or inherited from an msbs parent)
    else:  # SUBNET, unset, LOCALHOST with static peers: the loopback profile would cut the other hosts off
        want = {PROFILE_ENV: None} if is_ours else {}
        if rng in ('', 'SUBNET', 'SYSTEM_DEFAULT') and not environ.get('FASTDDS_BUILTIN_TRANSPORTS'):
            want['FASTDDS_BUILTIN_TRANSPORTS'] = 'UDPv4'
    return {k: v for k, v in want.items() if environ.get(k) != v}


def apply(environ: MutableMapping[str, str], change: Mapping[str, str | None]) -> MutableMapping[str, str]:
    """``environ`` with ``change`` applied (None removes a variable); returns ``environ``."""
    for key, value in change.items():
        if value is None:
            environ.pop(key, None)
        else:
            environ[key] = value
    return environ


def configure(environ: MutableMapping[str, str] | None = None) -> None:
    """Apply :func:`process_env` to this process's environment (before its first ``rclpy.init``)."""
    target = os.environ if environ is None else environ
    apply(target, process_env(target))


def uses_shared_memory(pid: int | str = 'self') -> bool:
    """Whether process ``pid`` maps a Fast DDS shared-memory segment (its ``/proc/PID/maps``)."""
    try:
        maps = Path(f'/proc/{pid}/maps').read_text()
    except OSError:
        return False
    return '/dev/shm/fastrtps_' in maps or '/dev/shm/fast_datasharing' in maps
