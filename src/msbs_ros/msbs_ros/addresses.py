"""Network addresses the graph binds to or talks to: one check, used by the launcher and the live view."""
from __future__ import annotations

import ipaddress

from msbs_core.errors import ConfigError


def check_host(host: str, allow_remote: bool) -> None:
    """ConfigError unless ``host`` is a loopback address (or ``allow_remote``)."""
    try:
        loopback = host == 'localhost' or ipaddress.ip_address(host).is_loopback
    except ValueError:
        raise ConfigError('live_view', 'host', f'{host!r} is not an IP address', 'e.g. 127.0.0.1') from None
    if not loopback and not allow_remote:
        raise ConfigError('live_view', 'host', f'{host} is not a loopback address',
                          '127.0.0.1, or msbs launch --foxglove-host to expose the live view on purpose')
