"""The device implementation of the rig interface: coil-current commands out, laser readings in, over UDP.

Talks to an external device process (a real rig's I/O computer, or :mod:`msbs_ros.hardware.device_emulator`)
with the protocol of :mod:`msbs_ros.hardware.protocol` on 127.0.0.1 (the host must be a loopback address: the
link carries actuator commands and has no authentication).  ``on_configure`` opens the socket and waits for the
device to answer a hello (an ACTIVATE command: "hold at your state"); ``on_activate`` takes the device's actual
currents as the held command (command = state); ``write`` sends one COMMAND per period; ``read`` drains the
socket and returns the newest valid STATE.  Bad datagrams are dropped and counted by reason; a device silent for
``device_timeout`` is reported as the fault 'device silent' (the node then goes to on_error).  The hello carries
the run's coil count (``n_coils``); a device whose STATE carries another count is refused: ``on_configure`` fails
with :attr:`DeviceRig.refusal` naming both counts, and the node exits 2.
"""
from __future__ import annotations

import ipaddress
import math
import socket
import time
from collections import Counter, deque
from collections.abc import Sequence
from typing import Any

from msbs_ros.hardware import protocol as wire
from msbs_ros.hardware.interface import CallbackReturn, Reading, RigInterface


class DeviceRig(RigInterface):
    hardware_id = 'msbs_device_rig'
    modes = ('realtime',)

    def __init__(self) -> None:
        self.sock: socket.socket | None = None
        self.addr: tuple[str, int] | None = None
        self.seq = 0
        self.last_state: wire.StatePacket | None = None
        self._last_state_seq: int | None = None
        self._last_rx = 0.0
        self.timeout = 0.05
        self.counters: Counter[str] = Counter()
        self._sent: dict[int, float] = {}
        self.rtt: deque[float] = deque(maxlen=5000)
        self._fresh = False
        self.refusal: str | None = None  #: why on_configure refused the device (coil-count mismatch)
        self._rig = 'the run\'s rig'

    # -- lifecycle -----------------------------------------------------------------------------------------
    def on_configure(self, config: dict[str, Any]) -> CallbackReturn:
        host = str(config.get('host', '127.0.0.1'))
        local = ipaddress.ip_address(host).is_loopback
        if not local and not config.get('allow_remote'):
            raise ValueError(f'device_host {host!r}: the device link stays on this host (a loopback address) unless '
                             'a remote device is asked for explicitly (device_remote, msbs launch --device-host)')
        self.addr = (host, int(config['port']))
        self.timeout = float(config.get('device_timeout', 0.05))
        self.n_coils = int(config.get('n_coils', self.n_coils))
        self._rig = f"the run's rig ({config['rig_file']})" if config.get('rig_file') else self._rig
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, 0) if local else ('0.0.0.0', 0))  # noqa: S104 - connect() below filters the peer
        if not local:
            self.sock.connect(self.addr)  # datagrams from the device's address and port only
        self.sock.setblocking(False)
        deadline = time.monotonic() + float(config.get('connect_timeout', 10.0))
        while time.monotonic() < deadline:
            self._send(0, [0.0] * self.n_coils, wire.ACTIVATE)
            end = time.monotonic() + 0.1
            while time.monotonic() < end:
                self._drain()
                if self.refusal is not None:
                    return CallbackReturn.FAILURE
                if self.last_state is not None:
                    return CallbackReturn.SUCCESS
                time.sleep(0.005)
        self.counters['configure timeouts'] += 1
        return CallbackReturn.FAILURE

    def on_activate(self) -> CallbackReturn:
        self._send(0, self.last_state.currents, wire.ACTIVATE)  # command = state: hold the actual currents
        return CallbackReturn.SUCCESS

    def on_deactivate(self) -> CallbackReturn:
        if self.sock is not None:
            self._send(0, [0.0] * self.n_coils, wire.DEACTIVATE)
        return CallbackReturn.SUCCESS

    def on_error(self, reason: str) -> CallbackReturn:
        self.counters['errors'] += 1
        return self.on_deactivate()

    def on_cleanup(self) -> CallbackReturn:
        if self.sock is not None:
            self.sock.close()
            self.sock = None
        return CallbackReturn.SUCCESS

    # -- I/O -----------------------------------------------------------------------------------------------
    def _send(self, t_cmd: int, currents: Sequence[float], flags: int = 0) -> None:
        self.seq = (self.seq + 1) & 0xFFFFFFFF
        echo = self.last_state.seq if self.last_state is not None else 0
        now = time.monotonic_ns()
        self._sent[self.seq] = now * 1e-9
        if len(self._sent) > 2000:
            for k in list(self._sent)[:1000]:
                del self._sent[k]
        try:
            self.sock.sendto(wire.pack_command(self.seq, now, t_cmd, echo, currents, flags), self.addr)
            self.counters['commands sent'] += 1
        except OSError:
            self.counters['send errors'] += 1

    def _drain(self) -> None:
        while True:
            try:
                data, _ = self.sock.recvfrom(4096)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                self.counters['receive errors'] += 1  # e.g. ECONNREFUSED: the device is not (yet) there
                return
            try:
                pkt = wire.unpack(data, self.n_coils)
            except wire.CoilCountError as exc:
                self.counters['packets rejected: coil count'] += 1
                if exc.got and self.last_state is None:  # at the handshake: the device is another rig
                    self.refusal = (f'the device at udp://{self.addr[0]}:{self.addr[1]} drives {exc.got} coils; '
                                    f'{self._rig} has {self.n_coils}: not commanding it (give the run the '
                                    'device\'s rig file as plant.rig_file)')
                continue
            except wire.ProtocolError:
                self.counters['packets rejected: malformed'] += 1
                continue
            if not isinstance(pkt, wire.StatePacket):
                self.counters['packets rejected: wrong type'] += 1
                continue
            if not wire.newer(pkt.seq, self._last_state_seq):
                self.counters['packets rejected: stale seq'] += 1
                continue
            if self._last_state_seq is not None:
                gap = ((pkt.seq - self._last_state_seq) & 0xFFFFFFFF) - 1
                if gap:
                    self.counters['states lost'] += gap
            self._last_state_seq = pkt.seq
            self.last_state = pkt
            self._fresh = True
            self._last_rx = time.monotonic()
            self.counters['states'] += 1
            sent = self._sent.pop(pkt.echo, None)
            if sent is not None:
                self.rtt.append(time.monotonic() - sent)

    def write(self, t: float, commands: Sequence[float]) -> None:
        self._send(int(t * 1e9), commands)

    def read(self, t: float) -> Reading:
        self._drain()
        s = self.last_state
        faults = ('device silent',) if time.monotonic() - self._last_rx > self.timeout else ()
        fresh, self._fresh = self._fresh, False
        measured = s.measured if fresh and s.status & wire.MEASURED_VALID else None
        truth_ok = fresh and s.status & wire.TRUTH_VALID
        events = []
        if fresh and s.status & wire.TOUCHDOWN:
            # in the run's time (the device's sample clock is its own CLOCK_MONOTONIC): the reading's period
            events.append(('floor or wall', t, tuple(s.truth[:3]) if truth_ok else (math.nan,) * 3))
        if s.status & wire.WATCHDOG_TRIPPED:
            faults = (*faults, 'device watchdog tripped')
        return Reading(s.t_sample * 1e-9, measured, s.currents, s.truth[:7] if truth_ok else None,
                       s.truth[7:] if truth_ok else None, events, faults)

    def currents(self) -> list[float]:
        return list(self.last_state.currents) if self.last_state is not None else [0.0] * self.n_coils

    def set_external_wrench(self, wrench: Sequence[float], t_eff: float) -> None:
        self.seq = (self.seq + 1) & 0xFFFFFFFF
        self.sock.sendto(wire.pack_wrench(self.seq, time.monotonic_ns(), int(t_eff * 1e9), wrench), self.addr)

    def status(self) -> dict[str, str]:
        out = {k: str(v) for k, v in sorted(self.counters.items())}
        if self.rtt:
            r = sorted(self.rtt)
            out['command -> state round trip p50 [ms]'] = f'{r[len(r) // 2] * 1e3:.3f}'
            out['command -> state round trip p99 [ms]'] = f'{r[int(len(r) * 0.99)] * 1e3:.3f}'
        return out
