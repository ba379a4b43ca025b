"""The device link off loopback: refused unless asked for explicitly, and working when it is."""
from __future__ import annotations

import socket
import threading

import pytest
from msbs_ros.hardware.device import DeviceRig
from msbs_ros.hardware.device_emulator import run as run_emulator
from msbs_ros.hardware.interface import CallbackReturn, Lifecycle


def _non_loopback_address() -> str | None:
    """An IPv4 address of this host that is not loopback (the source of a route to a documentation address)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(('192.0.2.254', 9))  # no packet is sent: this only picks the route's source address
            address = s.getsockname()[0]
        except OSError:
            return None
    return None if address.startswith('127.') or address == '0.0.0.0' else address


def test_the_emulator_refuses_a_remote_host_without_allow_remote():
    with pytest.raises(SystemExit, match='without --allow-remote'):
        run_emulator(47999, host='10.1.2.3', duration=0.1)


def test_the_device_rig_refuses_a_remote_host_unless_allowed():
    with pytest.raises(ValueError, match='asked for explicitly'):
        DeviceRig().on_configure({'host': '10.0.0.1', 'port': 47000})


def test_an_explicit_remote_device_link_works():
    address = _non_loopback_address()
    if address is None:
        pytest.skip('this host has no non-loopback IPv4 address to stand for the remote device')
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((address, 0))
        port = s.getsockname()[1]
    counters = {}
    with open('/dev/null', 'w') as null:
        th = threading.Thread(target=lambda: counters.update(run_emulator(port, host=address, duration=1.5,
                                                                           out=null, allow_remote=True)),
                              daemon=True)
        th.start()
        life = Lifecycle(DeviceRig())
        assert life.configure({'host': address, 'port': port, 'allow_remote': True, 'device_timeout': 0.05,
                               'connect_timeout': 5.0}) is CallbackReturn.SUCCESS
        life.activate()
        th.join(timeout=10)
    assert counters['commands'] > 0 and counters['states'] > 0, counters  # both ways over the non-loopback link
    life.deactivate()
    life.cleanup()
