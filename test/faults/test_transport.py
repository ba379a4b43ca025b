"""The graph's DDS transport: no Fast DDS shared memory, so a SIGKILLed process's segments cannot hang the next.

A participant that opens a shared-memory port a SIGKILLed process held can spin for ever inside
``rmw_create_node`` (a CI run did: ``SharedMemGlobal::open_port_internal ... spin_wait::yield``).  Every msbs
entry point therefore uses UDPv4 only (``msbs_ros.transport``).  The test leaves stale segments on purpose (a
plain rclpy process on rmw's own LOCALHOST transports, SIGKILLed while publishing), then starts and SIGKILLs a
real node of the graph many times on the same domain: every new one comes up, is heard, and maps no segment.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from msbs_testing.graph import Probe, ros_env

from msbs_ros import qos, transport

pytestmark = pytest.mark.graph

#: a plain rclpy publisher as another program would run it (rmw's defaults: shared memory on LOCALHOST)
PLAIN_PUBLISHER = textwrap.dedent('''
    import rclpy, sys
    from std_msgs.msg import Header
    rclpy.init()
    node = rclpy.create_node('plain_shm_publisher')
    pub = node.create_publisher(Header, '/shm_probe', 10)
    print('UP', flush=True)
    while True:
        pub.publish(Header(frame_id='x' * 2000))
        rclpy.spin_once(node, timeout_sec=0.001)
''')


def from_sensor(probe: Probe) -> int:
    """/diagnostics arrays received with a laser_sensor status in them."""
    return sum(any('laser_sensor' in st.name for st in m.status) for _, m in list(probe.received['/diagnostics']))


def wait_until(condition, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f'{what} within {timeout:g} s')
        time.sleep(0.05)


def kill(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)


def test_process_env_rules():
    ours = str(transport.profile_file())
    assert transport.profile_file() is not None, 'config/fastdds/udp_localhost.xml is not found'
    local = transport.process_env({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'})
    assert local == {transport.PROFILE_ENV: ours, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT'}
    # idempotent, and a LOCALHOST range inherited beside our profile is switched again
    assert transport.process_env({**local}) == {}
    assert transport.process_env({transport.PROFILE_ENV: ours, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}) == \
        {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT'}
    assert transport.process_env({'ROS_LOCALHOST_ONLY': '1'})[transport.PROFILE_ENV] == ours
    assert transport.process_env({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}) == {'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}
    assert transport.process_env({}) == {'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}
    # the user's own choices are left alone
    assert transport.process_env({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', transport.PROFILE_ENV: '/x.xml'}) == {}
    assert transport.process_env({'FASTDDS_BUILTIN_TRANSPORTS': 'SHM'}) == {}
    assert transport.process_env({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'OFF'}) == {}
    assert transport.process_env({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_STATIC_PEERS': 'h'}) == {}
    # inherited from a configured parent, then another range or peers: the loopback profile goes again
    assert transport.process_env({**local, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}) == \
        {transport.PROFILE_ENV: None, 'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}
    assert transport.process_env({**local, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_STATIC_PEERS': 'h'}) \
        == {transport.PROFILE_ENV: None}
    assert transport.process_env({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'MSBS_DDS_TRANSPORT': 'rmw'}) == {}
    # rmw asked for under an msbs parent: our profile is taken back out
    assert transport.apply({**local, 'MSBS_DDS_TRANSPORT': 'rmw'},
                           transport.process_env({**local, 'MSBS_DDS_TRANSPORT': 'rmw'})) == \
        {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'MSBS_DDS_TRANSPORT': 'rmw'}


def test_sigkilled_nodes_leave_nothing_that_hangs_the_next(domain_id, tmp_path):
    env = ros_env(domain_id, HOME=str(tmp_path))
    # stale segments first: a plain rmw participant (shared memory) SIGKILLed while publishing
    plain_env = transport.apply(dict(env, MSBS_DDS_TRANSPORT='rmw'),
                                transport.process_env(dict(env, MSBS_DDS_TRANSPORT='rmw')))
    plain = subprocess.Popen([sys.executable, '-c', PLAIN_PUBLISHER], env=plain_env, stdout=subprocess.PIPE,
                             text=True)
    try:
        assert plain.stdout.readline().strip() == 'UP'
        wait_until(lambda: transport.uses_shared_memory(plain.pid), 30, 'the plain rmw publisher mapped no segment')
        time.sleep(0.3)  # let it publish mid-flight (the kill must land while its ports are in use)
    finally:
        kill(plain)
    from diagnostic_msgs.msg import DiagnosticArray

    probe = Probe(domain_id, [(DiagnosticArray, '/diagnostics', qos.DIAGNOSTICS)])
    try:
        for round_ in range(8):
            node = subprocess.Popen([sys.executable, '-m', 'msbs_ros.nodes.laser_sensor', '--ros-args',
                                     '-p', 'diagnostics_period:=0.1'], env=env, cwd=tmp_path,
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            try:
                before = from_sensor(probe)
                wait_until(lambda b=before: from_sensor(probe) > b + 2, 60,
                           f'round {round_}: the new laser_sensor was not heard on /diagnostics')
                assert node.poll() is None, f'round {round_}: the node exited ({node.returncode})'
                assert not transport.uses_shared_memory(node.pid), \
                    f'round {round_}: the node maps a Fast DDS shared-memory segment'
            finally:
                kill(node)
    finally:
        probe.close()
        # leave no stale segment to other programs on this machine (Fast DDS's own cleaner)
        fastdds = Path(sys.executable).parent / 'fastdds'
        if fastdds.exists():
            subprocess.run([str(fastdds), 'shm', 'clean'], capture_output=True, timeout=60, check=False)
    assert not transport.uses_shared_memory(), 'the test process maps a Fast DDS shared-memory segment'
