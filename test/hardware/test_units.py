"""Hardware interface without ROS processes: wire protocol, lifecycle, watchdog, device end to end, plugins."""
from __future__ import annotations

import math
import socket
import struct
import threading
import time

import numpy as np
import pytest
from msbs_core.components.watchdog import CommandWatchdog
from msbs_core.control import registry as controllers
from msbs_core.errors import ConfigError
from msbs_core.sim import experiments
from msbs_core.sim.report import format_result
from msbs_core.sim.simulation import Simulation
from msbs_ros.hardware import protocol as wire
from msbs_ros.hardware.device import DeviceRig
from msbs_ros.hardware.device_emulator import run as run_emulator
from msbs_ros.hardware.emulated import EmulatedRig
from msbs_ros.hardware.interface import CallbackReturn, Lifecycle, LifecycleError, State

STATE_ARGS = dict(t_sample=5, echo=3, status=wire.MEASURED_VALID | wire.TRUTH_VALID,
                  measured=(0.0, 0.0, -0.04, 0.0, 0.0, 0.0, 1.0), currents=(1.0,) * 8,
                  truth=(0.0,) * 6 + (1.0,) + (0.0,) * 6)


def test_protocol_round_trip_and_fixed_sizes():
    data = wire.pack_command(7, 123, 456, 9, [float(i) for i in range(8)], wire.ACTIVATE)
    assert len(data) == wire.size(wire.COMMAND) == 104
    cmd = wire.unpack(data)
    assert (cmd.seq, cmd.t_send, cmd.t_cmd, cmd.echo, cmd.flags) == (7, 123, 456, 9, wire.ACTIVATE)
    assert cmd.currents == tuple(float(i) for i in range(8))
    st = wire.unpack(wire.pack_state(1, 2, **STATE_ARGS))
    assert len(wire.pack_state(1, 2, **STATE_ARGS)) == 264 and st.measured[2] == -0.04 and st.echo == 3
    assert wire.unpack(wire.pack_wrench(1, 2, 3, [0.5] * 6)).wrench == (0.5,) * 6


@pytest.mark.parametrize('mutate, match', [
    (lambda d: d[:-1], 'length field|bytes'),
    (lambda d: d[:30] + bytes([d[30] ^ 1]) + d[31:], 'CRC'),
    (lambda d: b'XXXX' + d[4:], 'magic'),
    (lambda d: d[:4] + b'\x09' + d[5:], 'version'),
    (lambda d: d[:5] + b'\x07' + d[6:], 'type'),
    (lambda d: b'', 'shorter'),
])
def test_protocol_rejects_corrupt_datagrams(mutate, match):
    with pytest.raises(wire.ProtocolError, match=match):
        wire.unpack(mutate(wire.pack_command(1, 0, 0, 0, [0.0] * 8)))


def test_protocol_rejects_non_finite_and_non_unit_values():
    with pytest.raises(wire.ProtocolError, match='non-finite'):
        wire.unpack(wire.pack_command(1, 0, 0, 0, [0.0] * 7 + [math.nan]))
    bad = dict(STATE_ARGS, measured=(0.0, 0.0, -0.04, 0.0, 0.0, 0.0, 1.1))
    with pytest.raises(wire.ProtocolError, match='unit quaternion'):
        wire.unpack(wire.pack_state(1, 2, **bad))
    assert wire.newer(0, 0xFFFFFFFF) and not wire.newer(5, 5) and not wire.newer(4, 5)


def test_watchdog_holds_then_ramps_linearly_to_zero():
    wd = CommandWatchdog(timeout=0.05, ramp_time=0.1)
    assert wd.output(0.0) == [] and not wd.expired(10.0)  # not armed before the first command
    wd.feed(1.0, [4.0, -2.0])
    assert wd.output(1.04) == [4.0, -2.0]
    assert wd.output(1.10) == pytest.approx([2.0, -1.0])  # tripped at 1.05, half-way down
    assert wd.output(1.16) == [0.0, 0.0] and wd.zero_at == 1.16 and wd.trips == 1
    wd.feed(2.0, [1.0, 1.0])
    assert wd.tripped_at is None and wd.output(2.01) == [1.0, 1.0]


def test_lifecycle_order_and_command_equals_state_on_activation():
    rig = EmulatedRig()
    life = Lifecycle(rig)
    with pytest.raises(LifecycleError, match='read in state unconfigured'):
        life.read(0.0)
    assert life.configure({'seed': 0}) is CallbackReturn.SUCCESS and life.state is State.INACTIVE
    with pytest.raises(LifecycleError, match='write in state inactive'):
        life.write(0.0, [0.0] * 8)
    # currents already flowing when activated: the held command is exactly them, nothing jumps
    rig.sim.amplifier._i = [1.5] * 8
    life.activate()
    assert rig._held == [1.5] * 8 and life.state is State.ACTIVE
    with pytest.raises(LifecycleError, match='7 currents'):
        life.write(0.0, [0.0] * 7)
    r = life.read(0.0)
    assert r.measured is not None and len(r.measured) == 7 and r.true_pose is not None
    life.deactivate()
    assert rig.currents() == [0.0] * 8 and life.state is State.INACTIVE
    life.fail('test')
    assert life.state is State.UNCONFIGURED and life.error == 'test'


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def test_device_rig_end_to_end_against_the_emulator():
    """The device implementation over UDP against the device emulator: hello, command = state, periods, bad
    datagrams counted and dropped, the emulator's own watchdog, and 'device silent' once it is gone."""
    port = _free_port()
    counters = {}
    th = threading.Thread(target=lambda: counters.update(run_emulator(port, duration=2.0, watchdog=0.05,
                                                                       ramp=0.05, out=open('/dev/null', 'w'))),
                          daemon=True)
    th.start()
    dev = DeviceRig()
    life = Lifecycle(dev)
    assert life.configure({'port': port, 'device_timeout': 0.05, 'connect_timeout': 5.0}) is CallbackReturn.SUCCESS
    life.activate()
    held = dev.currents()
    assert held == [0.0] * 8  # the emulator starts at rest: command = state = 0
    readings = []
    t_end = time.monotonic() + 0.3
    while time.monotonic() < t_end:
        life.write(0.0, held)
        r = life.read(0.0)
        if r.measured is not None:
            readings.append(r)
        time.sleep(0.001)
    assert len(readings) > 50
    assert all(abs(r.measured[2] + 0.04) < 1e-3 and np.isfinite(r.currents).all() for r in readings)
    # garbage from a stranger is dropped and counted by the emulator, and does not stop it
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(b'MSBS garbage', ('127.0.0.1', port))
        s.sendto(wire.pack_command(1, 0, 0, 0, [0.0] * 8)[:-4] + struct.pack('<I', 0), ('127.0.0.1', port))
    # stop commanding: the emulator's watchdog trips and says so in STATE
    t_end = time.monotonic() + 0.3
    tripped = False
    while time.monotonic() < t_end and not tripped:
        tripped = 'device watchdog tripped' in life.read(0.0).faults
        time.sleep(0.005)
    assert tripped
    th.join(timeout=5)
    life.read(0.0)  # drain what the emulator sent before it stopped
    time.sleep(0.1)
    assert 'device silent' in life.read(0.0).faults
    assert counters['packets rejected: malformed'] == 2
    life.deactivate()
    life.cleanup()


def test_device_rig_refuses_a_non_loopback_host():
    with pytest.raises(ValueError, match='loopback'):
        DeviceRig().on_configure({'host': '10.0.0.1', 'port': 47000})


def test_plugin_registry_and_unknown_plugin():
    assert {'pd', 'lqr'} <= set(controllers.available())
    with pytest.raises(ConfigError, match="no controller plugin 'nope'"):
        controllers.load('nope')


def test_both_plugins_hold_the_step_experiment_in_process():
    """pd and lqr on the paper's step experiment (in-process); prints both RMSE tables beside the paper's."""
    results = {}
    for name in ('pd', 'lqr'):
        sim = Simulation(seed=0, controller=name)
        sched = experiments.step_schedule(sim.config, np.array(sim.spec.equilibrium))
        traj = sim.run(sched)
        assert not traj.events, f'{name}: touchdown'
        r = experiments.step_rmse(traj, sched.windows['step'])
        results[name] = np.array([r[a] for a in experiments.AXES])
        print(f'\ncontroller plugin {name}:\n' + format_result({'experiment': 'step', 't': traj.t,
                                                                'rmse': results[name]}))
    for name, rmse in results.items():
        assert np.all(rmse[:3] < 0.5e-3) and np.all(rmse[3:] < np.radians(0.5)), (name, rmse)
    assert not np.allclose(results['pd'], results['lqr'])  # genuinely different laws
