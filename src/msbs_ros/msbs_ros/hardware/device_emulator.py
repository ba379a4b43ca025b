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

from msbs_core.components.watchdog import CommandWatchdog
from msbs_core.errors import MsbsError

from msbs_ros.hardware import protocol as wire
from msbs_ros.hardware.emulated import EmulatedRig


def run(port: int, host: str = '127.0.0.1', seed: int = 0, watchdog: float = 0.02, ramp: float = 0.05,
        duration: float | None = None, out=sys.stdout, allow_remote: bool = False,
        config: str | None = None) -> Counter:
    from msbs_ros.node_defaults import run_config

    if not ipaddress.ip_address(host).is_loopback and not allow_remote:
        raise SystemExit(f'device_emulator: --host {host}: only a loopback address is allowed without --allow-remote')
    rig = EmulatedRig()
    rig.on_configure({'seed': seed, 'run_config': run_config(config), 'start_with_bias': True})
    rig.on_activate()
    n = rig.n_coils
    dt = rig.dt
    wd = CommandWatchdog(watchdog, ramp)
    counters: Counter[str] = Counter()
    stop = {'flag': False}
    if threading.current_thread() is threading.main_thread():
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, lambda *_: stop.update(flag=True))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((host, port))
    sock.setblocking(False)
    print(f'device_emulator: listening on udp://{host}:{port}, period {dt * 1e3:g} ms, {n} coils', file=out,
          flush=True)
    peer = None
    last_cmd_seq = None
    last_wrench_seq = None
    echo = 0
    seq = 0
    held = rig.currents()
    touchdown = False
    driven = False  #: a current command has arrived: the plant runs
    t_end = None if duration is None else time.monotonic() + duration
    next_tick = None
    while not stop['flag'] and (t_end is None or time.monotonic() < t_end):
        timeout = 0.1 if next_tick is None else max(0.0, next_tick - time.monotonic())
        ready, _, _ = select.select([sock], [], [], timeout)
        if ready:
            while True:
                try:
                    data, addr = sock.recvfrom(4096)
                except (BlockingIOError, InterruptedError):
                    break
                try:
                    pkt = wire.unpack(data, n)
                except wire.CoilCountError as exc:
                    if not counters['packets rejected: coil count']:
                        print(f'device_emulator: a COMMAND from {addr[0]}:{addr[1]} carries {exc.got} coil currents; '
                              f'this device drives {n} coils: not applied', file=out, flush=True)
                    counters['packets rejected: coil count'] += 1
                    seq = (seq + 1) & 0xFFFFFFFF
                    t_ns = time.monotonic_ns()
                    try:  # the node learns the count this device drives and refuses it
                        sock.sendto(wire.pack_state(seq, t_ns, t_ns, echo, 0, (0.0,) * 6 + (1.0,), held,
                                                    (0.0,) * 13), addr)
                    except OSError:
                        counters['send errors'] += 1
                    continue
                except wire.ProtocolError:
                    counters['packets rejected: malformed'] += 1
                    continue
                if isinstance(pkt, wire.Command):
                    if not wire.newer(pkt.seq, last_cmd_seq):
                        counters['packets rejected: stale seq'] += 1
                        continue
                    last_cmd_seq, echo, peer = pkt.seq, pkt.seq, addr
                    counters['commands'] += 1
                    now = time.monotonic()
                    if pkt.flags & wire.ACTIVATE:
                        wd.feed(now, held)  # hold at the state
                        wd.last_feed = None  # not armed until the first real command
                    elif pkt.flags & wire.DEACTIVATE:
                        wd.feed(now, [0.0] * n)
                        wd.last_feed = None
                        held = [0.0] * n
                    else:
                        wd.feed(now, pkt.currents)
                        held = list(pkt.currents)
                        driven = True
                    if next_tick is None:
                        next_tick = now
                elif isinstance(pkt, wire.Wrench):
                    if wire.newer(pkt.seq, last_wrench_seq):
                        last_wrench_seq = pkt.seq
                        rig.set_external_wrench(pkt.wrench, pkt.t_eff * 1e-9)
                else:
                    counters['packets rejected: wrong type'] += 1
        now = time.monotonic()
        if next_tick is None or now < next_tick:
            continue
        next_tick += dt
        if now - next_tick > 2 * dt:
            counters['ticks skipped'] += 1
            next_tick = now + dt
        u = wd.output(now) if wd.last_feed is not None else list(held)
        if wd.tripped_at is not None and counters['watchdog trips'] < wd.trips:
            counters['watchdog trips'] = wd.trips
            print(f'device_emulator: no command for {watchdog * 1e3:g} ms: watchdog ramps the currents to zero',
                  file=out, flush=True)
        if driven:
            rig.write(rig.t, u)
        r = rig.read(rig.t)
        touchdown = touchdown or bool(r.events)
        status = wire.TRUTH_VALID | (wire.MEASURED_VALID if driven and r.measured is not None else 0)
        status |= wire.WATCHDOG_TRIPPED if wd.tripped_at is not None else 0
        status |= wire.TOUCHDOWN if r.events else 0
        seq = (seq + 1) & 0xFFFFFFFF
        t_ns = time.monotonic_ns()
        pkt = wire.pack_state(seq, t_ns, t_ns, echo, status, r.measured or (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
                              r.currents, (*r.true_pose, *r.true_twist))
        if peer is not None:
            try:
                sock.sendto(pkt, peer)
                counters['states'] += 1
            except OSError:
                counters['send errors'] += 1
    sock.close()
    print(f'device_emulator: stopped; {dict(counters)}', file=out, flush=True)
    return counters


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
