"""The hardware layer with rigs of other than 8 coils, without ROS processes: the wire protocol carries n currents
(8-coil bytes unchanged), the emulated and device rigs take n from the run's rig, a coil-count mismatch between
the device and the run is refused at the handshake naming both counts."""
from __future__ import annotations

import io
import socket
import threading
import time

import numpy as np
import pytest
from design.rigs import RIGS
from msbs_core.sim.run_config import load_run_config
from msbs_ros.hardware import protocol as wire
from msbs_ros.hardware.device import DeviceRig
from msbs_ros.hardware.device_emulator import run as run_emulator
from msbs_ros.hardware.emulated import EmulatedRig
from msbs_ros.hardware.interface import CallbackReturn, Lifecycle, LifecycleError

TRUTH = (0.0,) * 6 + (1.0,) + (0.0,) * 6
POSE = (0.0, 0.0, -0.04, 0.0, 0.0, 0.0, 1.0)


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _run_config(tmp_path, n: int):
    path = tmp_path / f'run{n}.yaml'
    path.write_text(f'plant:\n  rig_file: {RIGS[n]}\n  table: rig\n')
    return path


@pytest.mark.parametrize('n', [4, 6, 12])
def test_packets_carry_n_currents_and_a_receiver_of_another_count_refuses_them(n):
    currents = [0.5 * i - 1.0 for i in range(n)]
    cmd = wire.pack_command(3, 10, 20, 1, currents)
    state = wire.pack_state(4, 11, 21, 3, wire.MEASURED_VALID, POSE, currents, TRUTH)
    assert len(cmd) == wire.size(wire.COMMAND, n) == 20 + 16 + 8 * n + 4
    assert len(state) == wire.size(wire.STATE, n) == 20 + 176 + 8 * n + 4
    assert wire.unpack(cmd, n).currents == tuple(currents) == wire.unpack(cmd).currents
    got = wire.unpack(state, n)
    assert got.currents == tuple(currents) and got.measured == POSE and got.truth == TRUTH
    for data, kind in ((cmd, 'COMMAND'), (state, 'STATE')):
        with pytest.raises(wire.CoilCountError, match=f'{kind} carries {n} coil currents; this end.s rig has 8') as e:
            wire.unpack(data, 8)
        assert (e.value.got, e.value.expected) == (n, 8)


def test_the_8_coil_packets_are_the_original_fixed_layout():
    import struct
    currents = [float(i) for i in range(8)]
    body = struct.pack('<qII8d', 20, 1, wire.ACTIVATE, *currents)
    assert wire.pack_command(3, 10, 20, 1, currents, wire.ACTIVATE)[20:-4] == body
    assert wire.size(wire.COMMAND) == 104 and wire.size(wire.STATE) == 264


def test_a_length_that_is_no_coil_count_is_refused():
    data = wire.pack_command(1, 0, 0, 0, [0.0] * 6)
    head = bytearray(data[:20])
    head[6:8] = (len(data) - 24 + 4).to_bytes(2, 'little')  # 4 more bytes: not a whole float64
    with pytest.raises(wire.ProtocolError, match='length field'):
        wire.unpack(bytes(head) + data[20:-4] + b'\0\0\0\0' + data[-4:])
    with pytest.raises(wire.ProtocolError, match='0 coil currents'):
        wire.pack_command(1, 0, 0, 0, [])


def test_emulated_rig_takes_the_coil_count_from_the_run_config(tmp_path):
    rig = EmulatedRig()
    life = Lifecycle(rig)
    assert life.configure({'run_config': load_run_config(_run_config(tmp_path, 6))}) is CallbackReturn.SUCCESS
    life.activate()
    assert rig.n_coils == 6 and len(rig.currents()) == 6
    with pytest.raises(LifecycleError, match='write of 8 currents; expected 6'):
        life.write(0.0, [0.0] * 8)
    life.write(0.0, [0.0] * 6)
    assert len(life.read(rig.t).currents) == 6


def test_device_rig_of_6_coils_against_a_6_coil_device(tmp_path):
    port = _free_port()
    out = io.StringIO()
    th = threading.Thread(target=run_emulator, args=(port,), kwargs=dict(duration=1.5, out=out,
                          config=str(_run_config(tmp_path, 6))), daemon=True)
    th.start()
    dev = DeviceRig()
    life = Lifecycle(dev)
    assert life.configure({'port': port, 'n_coils': 6, 'connect_timeout': 5.0}) is CallbackReturn.SUCCESS
    life.activate()
    assert dev.currents() == [0.0] * 6
    deadline = time.monotonic() + 1.0
    measured = None
    while measured is None and time.monotonic() < deadline:
        life.write(0.0, [0.0] * 6)
        r = life.read(0.0)
        measured = r.measured
        time.sleep(0.002)
    assert measured is not None and len(r.currents) == 6 and np.isfinite(r.currents).all()
    life.deactivate()
    life.cleanup()
    th.join(timeout=5)
    assert '6 coils' in out.getvalue() and 'coil count' not in out.getvalue()


def test_device_rig_refuses_a_device_of_another_coil_count_naming_both():
    port = _free_port()
    out = io.StringIO()
    th = threading.Thread(target=run_emulator, args=(port,), kwargs=dict(duration=1.5, out=out), daemon=True)
    th.start()  # the shipped paper rig: 8 coils
    dev = DeviceRig()
    result = dev.on_configure({'port': port, 'n_coils': 6, 'rig_file': 'rig6.yaml', 'connect_timeout': 5.0})
    assert result is CallbackReturn.FAILURE
    assert dev.refusal is not None
    assert f'udp://127.0.0.1:{port} drives 8 coils; the run\'s rig (rig6.yaml) has 6' in dev.refusal
    assert dev.last_state is None  # nothing from that device was taken as a state
    dev.on_cleanup()
    th.join(timeout=5)
    said = out.getvalue()
    assert 'carries 6 coil currents; this device drives 8 coils: not applied' in said
    assert "'commands'" not in said  # no COMMAND of the wrong count was applied
