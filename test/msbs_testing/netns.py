"""Two "hosts" on one machine: two network namespaces joined by a veth pair with addresses of their own.

Root only (``ip netns``).  :func:`two_hosts` yields the pair and removes both namespaces (and with them the veth
pair) however the block ends.  Data must cross the veth, not Fast DDS's shared memory (the namespaces share
/dev/shm and the machine id, so Fast DDS would take them for one host): :data:`LINK_ENV` keeps the builtin
transports to UDPv4, as between two real hosts.
"""
from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

#: Fast DDS builtin transports of a process on one of the two hosts: UDP only (no shared memory across the link)
LINK_ENV = {'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}
SUBNET = '10.213.{n}.{host}'  #: a private /24 per pair (n from the pid), hosts .1 and .2


@dataclass(frozen=True)
class Host:
    netns: str  #: network namespace name
    address: str  #: its address on the veth
    device: str  #: its veth end

    def argv(self, *command: str) -> list[str]:
        """``command`` run inside this host's namespace."""
        return ['ip', 'netns', 'exec', self.netns, *command]

    def link_packets(self) -> tuple[int, int]:
        """(received, sent) packets on this host's veth end."""
        base = f'/sys/class/net/{self.device}/statistics'
        out = subprocess.run(self.argv('cat', f'{base}/rx_packets', f'{base}/tx_packets'), capture_output=True,
                             text=True, check=True).stdout.split()
        return int(out[0]), int(out[1])


def why_not() -> str | None:
    """Why two namespaces cannot be made here (None: they can)."""
    if shutil.which('ip') is None:
        return 'no ip(8) command (iproute2)'
    if os.geteuid() != 0:
        return 'ip netns needs root (CAP_SYS_ADMIN); run the suite as root, as CI does'
    probe = f'msbsprobe{os.getpid()}'
    made = subprocess.run(['ip', 'netns', 'add', probe], capture_output=True, text=True)
    if made.returncode != 0:
        return f'ip netns add is not permitted here: {made.stderr.strip()}'
    subprocess.run(['ip', 'netns', 'del', probe], capture_output=True)
    return None


def _ip(*args: str) -> None:
    done = subprocess.run(['ip', *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f'ip {" ".join(args)}: {done.stderr.strip()}')


@contextmanager
def two_hosts(tag: str = '') -> Iterator[tuple[Host, Host]]:
    """Namespaces ``msbs<tag><pid>a``/``b`` joined by a veth pair, 10.213.n.1 and .2/24, loopback up in each."""
    pid = os.getpid()
    n = pid % 250 + 1
    names = [f'msbs{tag}{pid}{s}' for s in 'ab']
    hosts = [Host(names[i], SUBNET.format(n=n, host=i + 1), f'mv{tag}{pid}{s}'[:15]) for i, s in enumerate('ab')]
    try:
        for h in hosts:
            _ip('netns', 'add', h.netns)
        _ip('link', 'add', hosts[0].device, 'type', 'veth', 'peer', 'name', hosts[1].device)
        for h in hosts:
            _ip('link', 'set', h.device, 'netns', h.netns)
            _ip('-n', h.netns, 'addr', 'add', f'{h.address}/24', 'dev', h.device)
            _ip('-n', h.netns, 'link', 'set', h.device, 'up')
            _ip('-n', h.netns, 'link', 'set', 'lo', 'up')
        yield hosts[0], hosts[1]
    finally:
        for h in hosts:  # deleting a namespace deletes its veth end, and the pair with it
            subprocess.run(['ip', 'netns', 'del', h.netns], capture_output=True)
