"""A device process speaking the rig wire protocol: the emulated rig behind UDP on 127.0.0.1 (no ROS).

``python -m msbs_ros.hardware.device_emulator --port 47000 [--config RUN.yaml] [--seed N] [--watchdog S] [--ramp S]``

It is what a real rig's I/O computer would be: a loop on its own clock at the control rate that, every period,
applies the newest valid COMMAND (through its own amplifier watchdog: no command for ``--watchdog`` seconds ->
currents ramped to zero over ``--ramp``), steps the emulated amplifiers and plant one period
(:class:`~msbs_ros.hardware.emulated.EmulatedRig`, the same components as the in-process simulation), samples
the laser sensor and sends a STATE to the peer that last sent a valid packet.  Its clock starts on the first valid
packet (the node's hello: STATEs from then on, truth only); the plant and the sensor start with the first current
command (the node's first period), so the model stays at its start pose until the node drives it (a rig of coils
alone, held there by bias currents, drifts off that open-loop unstable equilibrium while nobody closes the loop;
it starts with its bias currents flowing).  Its rig is the run configuration's (``--config``, else
``$MSBS_SIM_CONFIG`` over the shipped one, as the nodes read it); a COMMAND carrying another coil count is not
applied: it is counted, said once, and answered with a STATE (nothing valid in it but the device's own currents),
so the node sees the count this device drives and refuses it.  Bad datagrams are dropped and counted; the counts
are printed at exit.  Only a loopback address is accepted.  SIGINT/SIGTERM end it with exit code 0.
"""
from __future__ import annotations

import argparse
import ipaddress
import select
import signal
import socket
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable

from msbs_core.components.watchdog import CommandWatchdog
from msbs_core.errors import MsbsError

from msbs_ros.hardware import protocol as wire
from msbs_ros.hardware.emulated import EmulatedRig

#: the pose in a STATE whose measurement is not valid
NO_POSE = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


class DeviceEmulator:
    """The device's state between packets and periods: the rig, its watchdog, its socket, the peer."""

    def __init__(self, sock: socket.socket, rig: EmulatedRig, watchdog: float, ramp: float, out) -> None:
        self.sock, self.rig, self.out = sock, rig, out
        self.n, self.dt = rig.n_coils, rig.dt
        self.watchdog_s = watchdog
        self.wd = CommandWatchdog(watchdog, ramp)
        self.counters: Counter[str] = Counter()
        self.peer = None  #: the address that sent the last valid COMMAND: the STATEs go there
        self.last_cmd_seq: int | None = None
        self.last_wrench_seq: int | None = None
        self.echo = 0  #: the seq of the last valid COMMAND, echoed in each STATE
        self.seq = 0  #: the last STATE's seq
        self.held = rig.currents()  #: the newest commanded currents (A)
        self.driven = False  #: a current command has arrived: the plant runs
        self.next_tick: float | None = None  #: monotonic s of the next period (None: the clock has not started)

    def say(self, line: str) -> None:
        print(f'device_emulator: {line}', file=self.out, flush=True)

    def _send(self, pkt: bytes, addr) -> bool:
        try:
            self.sock.sendto(pkt, addr)
            return True
        except OSError:
            self.counters['send errors'] += 1
            return False

    def _next_seq(self) -> int:
        self.seq = (self.seq + 1) & 0xFFFFFFFF
        return self.seq

    def receive(self) -> None:
        """Every datagram waiting on the socket."""
        while True:
            try:
                data, addr = self.sock.recvfrom(4096)
            except (BlockingIOError, InterruptedError):
                return
            self.on_datagram(data, addr)

    def on_datagram(self, data: bytes, addr) -> None:
        counters = self.counters
        try:
            pkt = wire.unpack(data, self.n)
        except wire.CoilCountError as exc:
            if not counters['packets rejected: coil count']:
                self.say(f'a COMMAND from {addr[0]}:{addr[1]} carries {exc.got} coil currents; this device drives '
                         f'{self.n} coils: not applied')
            counters['packets rejected: coil count'] += 1
            t_ns = time.monotonic_ns()  # the node learns the count this device drives and refuses it
            self._send(wire.pack_state(self._next_seq(), t_ns, t_ns, self.echo, 0, NO_POSE, self.held,
                                       (0.0,) * 13), addr)
            return
        except wire.ProtocolError:
            counters['packets rejected: malformed'] += 1
            return
        if isinstance(pkt, wire.Command):
            self.on_command(pkt, addr)
        elif isinstance(pkt, wire.Wrench):
            if wire.newer(pkt.seq, self.last_wrench_seq):
                self.last_wrench_seq = pkt.seq
                self.rig.set_external_wrench(pkt.wrench, pkt.t_eff * 1e-9)
        else:
            counters['packets rejected: wrong type'] += 1

    def on_command(self, pkt: wire.Command, addr) -> None:
        """A COMMAND: activate (hold at the state), deactivate (zero), or currents; the clock starts with the
        first."""
        if not wire.newer(pkt.seq, self.last_cmd_seq):
            self.counters['packets rejected: stale seq'] += 1
            return
        self.last_cmd_seq, self.echo, self.peer = pkt.seq, pkt.seq, addr
        self.counters['commands'] += 1
        now, wd = time.monotonic(), self.wd
        if pkt.flags & wire.ACTIVATE:
            wd.feed(now, self.held)  # hold at the state
            wd.last_feed = None  # not armed until the first real command
        elif pkt.flags & wire.DEACTIVATE:
            wd.feed(now, [0.0] * self.n)
            wd.last_feed = None
            self.held = [0.0] * self.n
        else:
            wd.feed(now, pkt.currents)
            self.held = list(pkt.currents)
            self.driven = True
        if self.next_tick is None:
            self.next_tick = now

    def tick(self, now: float) -> None:
        """Period due: the watchdog's currents applied, the rig stepped and read, the STATE sent to the peer."""
        counters, wd, rig = self.counters, self.wd, self.rig
        self.next_tick += self.dt
        if now - self.next_tick > 2 * self.dt:
            counters['ticks skipped'] += 1
            self.next_tick = now + self.dt
        u = wd.output(now) if wd.last_feed is not None else list(self.held)
        if wd.tripped_at is not None and counters['watchdog trips'] < wd.trips:
            counters['watchdog trips'] = wd.trips
            self.say(f'no command for {self.watchdog_s * 1e3:g} ms: watchdog ramps the currents to zero')
        if self.driven:
            rig.write(rig.t, u)
        r = rig.read(rig.t)
        status = wire.TRUTH_VALID | (wire.MEASURED_VALID if self.driven and r.measured is not None else 0)
        status |= wire.WATCHDOG_TRIPPED if wd.tripped_at is not None else 0
        status |= wire.TOUCHDOWN if r.events else 0
        t_ns = time.monotonic_ns()
        pkt = wire.pack_state(self._next_seq(), t_ns, t_ns, self.echo, status, r.measured or NO_POSE, r.currents,
                              (*r.true_pose, *r.true_twist))
        if self.peer is not None and self._send(pkt, self.peer):
            counters['states'] += 1

    def loop(self, stopped: Callable[[], bool], t_end: float | None) -> None:
        """Packets as they come, a period at each tick, until ``stopped()`` or ``t_end`` (monotonic s)."""
        while not stopped() and (t_end is None or time.monotonic() < t_end):
            timeout = 0.1 if self.next_tick is None else max(0.0, self.next_tick - time.monotonic())
            ready, _, _ = select.select([self.sock], [], [], timeout)
            if ready:
                self.receive()
            now = time.monotonic()
            if self.next_tick is not None and now >= self.next_tick:
                self.tick(now)


def run(port: int, host: str = '127.0.0.1', seed: int = 0, watchdog: float = 0.02, ramp: float = 0.05,
        duration: float | None = None, out=sys.stdout, allow_remote: bool = False,
        config: str | None = None) -> Counter:
    """Serve ``host``:``port`` until SIGINT/SIGTERM (on the main thread) or ``duration`` s; the counts."""
    from msbs_ros.node_defaults import run_config

    if not ipaddress.ip_address(host).is_loopback and not allow_remote:
        raise SystemExit(f'device_emulator: --host {host}: only a loopback address is allowed without --allow-remote')
    rig = EmulatedRig()
    rig.on_configure({'seed': seed, 'run_config': run_config(config), 'start_with_bias': True})
    rig.on_activate()
    stop = {'flag': False}  # set from a signal handler: no lock taken there
    if threading.current_thread() is threading.main_thread():
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, lambda *_: stop.update(flag=True))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((host, port))
    sock.setblocking(False)
    device = DeviceEmulator(sock, rig, watchdog, ramp, out)
    device.say(f'listening on udp://{host}:{port}, period {rig.dt * 1e3:g} ms, {rig.n_coils} coils')
    try:
        device.loop(lambda: stop['flag'], None if duration is None else time.monotonic() + duration)
    finally:
        sock.close()
    device.say(f'stopped; {dict(device.counters)}')
    return device.counters


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='device_emulator', description=__doc__.split('\n\n')[0])
    p.add_argument('--port', type=int, required=True)
    p.add_argument('--host', default='127.0.0.1')
    p.add_argument('--allow-remote', action='store_true', help='listen on a non-loopback --host (the protocol has '
                   'no authentication: anyone who reaches the port drives the coils)')
    p.add_argument('--config', default=None, metavar='RUN.yaml', help='run configuration (its plant.rig_file is the '
                   'rig this device drives); default $MSBS_SIM_CONFIG over the shipped one')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--watchdog', type=float, default=0.02, help='s without a command before the ramp to zero')
    p.add_argument('--ramp', type=float, default=0.05, help='s of the ramp to zero')
    p.add_argument('--duration', type=float, default=None)
    a = p.parse_args(argv)
    from msbs_ros.process import take_priority, tie_to_launcher

    tie_to_launcher()
    take_priority()  # the device stands for hardware with a processor of its own: it runs beside the chain
    try:
        run(a.port, a.host, a.seed, a.watchdog, a.ramp, a.duration, allow_remote=a.allow_remote, config=a.config)
    except MsbsError as exc:
        print(f'device_emulator: error: {exc}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
