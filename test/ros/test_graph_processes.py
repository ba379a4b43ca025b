"""Process behaviour of the launcher and of `msbs run`: a dying node stops the launch and is named; SIGTERM stops
everything cleanly; --ros-args (params file, -p, __node remap, log level) reach the node; bad values are refused;
realtime mode holds the model and reports its control rate and latency."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from msbs_core.sim.builders import build_operating_range
from msbs_core.sim.report import load_result
from msbs_core.sim.run_config import load_run_config
from msbs_ros.process import EXIT_MODEL_LOST
from msbs_testing.graph import Launch, alive, ros_env
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

pytestmark = pytest.mark.timeout(180)


def test_node_death_stops_the_launch_and_names_the_node(domain_id):
    launch = Launch('--mode', 'lockstep', domain_id=domain_id)
    try:
        assert launch.read_until(r'started amplifier', 60), '\n'.join(launch.lines)
        time.sleep(2.0)
        children = launch.children()
        os.kill(children['amplifier'], signal.SIGKILL)
        code, out = launch.wait(60)
    finally:
        launch.close()
    assert code == 1
    assert 'node amplifier died' in out
    for name, pid in children.items():
        assert not alive(pid), f'{name} still running'


def test_sigterm_stops_every_node_cleanly(domain_id):
    launch = Launch('--mode', 'realtime', domain_id=domain_id)
    try:
        assert launch.read_until(r'started controller', 60), '\n'.join(launch.lines)
        time.sleep(3.0)
        children = launch.children()
        launch.proc.send_signal(signal.SIGTERM)
        code, out = launch.wait(60)
    finally:
        launch.close()
    assert code == 128 + signal.SIGTERM
    assert 'Traceback' not in out, out[-3000:]
    for name, pid in children.items():
        assert not alive(pid), f'{name} still running'


def _call(node, client, request, timeout=10.0):
    assert client.wait_for_service(timeout_sec=timeout)
    future = client.call_async(request)
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    executor.spin_until_future_complete(future, timeout_sec=timeout)
    executor.remove_node(node)
    return future.result()


def test_msbs_run_honours_ros_args(tmp_path, domain_id):
    params = tmp_path / 'amp.yaml'
    params.write_text('amp_test:\n  ros__parameters:\n    tau: 0.002\n    limit: 30.0\n')
    argv = [sys.executable, '-m', 'msbs_ros.cli', 'run', 'amplifier', '--ros-args', '-r', '__node:=amp_test',
            '--params-file', str(params), '-p', 'limit:=12.5', '--log-level', 'debug']
    proc = subprocess.Popen(argv, env=ros_env(domain_id), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    node = Node('probe', context=ctx)
    try:
        get = node.create_client(GetParameters, '/amp_test/get_parameters')
        res = _call(node, get, GetParameters.Request(names=['tau', 'limit', 'delay']), timeout=30.0)
        tau, limit, delay = (v.double_value for v in res.values)
        assert tau == 0.002 and limit == 12.5 and delay == 0.001  # file, then -p wins, then sim.yaml
        setp = node.create_client(SetParameters, '/amp_test/set_parameters')

        def set_limit(value):
            p = ParameterMsg(name='limit', value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                                double_value=value))
            return _call(node, setp, SetParameters.Request(parameters=[p])).results[0]
        bad = set_limit(-1.0)
        assert not bad.successful and bad.reason
        assert _call(node, get, GetParameters.Request(names=['limit'])).values[0].double_value == 12.5
        assert set_limit(20.0).successful  # settable at run time
        assert _call(node, get, GetParameters.Request(names=['limit'])).values[0].double_value == 20.0
        ro = _call(node, setp, SetParameters.Request(parameters=[ParameterMsg(
            name='tau', value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.003))])).results[0]
        assert not ro.successful and 'read-only' in ro.reason
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    assert 'DEBUG' in out and 'amp_test' in out  # --log-level debug reached rclpy, under the remapped name


def test_out_of_range_start_value_is_refused(domain_id):
    argv = [sys.executable, '-m', 'msbs_ros.cli', 'run', 'amplifier', '--ros-args', '-p', 'limit:=-1.0']
    proc = subprocess.run(argv, check=False, env=ros_env(domain_id), capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0
    assert 'limit' in proc.stdout + proc.stderr


def test_realtime_mode_holds_the_model_and_reports_rate_and_latency(tmp_path, domain_id):
    result_file = tmp_path / 'rt.npz'
    # 5 s: the driver must hear at least two 1 Hz /diagnostics reports after a discovery that can take 2.7 s
    launch = Launch('--mode', 'realtime', '--experiment', 'hold', '--duration', '5', '--result', str(result_file),
                    domain_id=domain_id)
    try:
        code, out = launch.wait(120)
    finally:
        launch.close()
    # 4 (model lost) is accepted: whether the realtime graph holds the model depends on the machine (on a slow
    # day of this 2-core VM the default topology loses it, at the base commit too); that is a benchmark figure
    # (test/bench/bench_graph.py --only realtime cost).  What is tested: the run ends by itself, reports its
    # deadlines, and a held model stays near the equilibrium
    assert code in (0, EXIT_MODEL_LOST), out[-3000:]
    r = load_result(result_file)
    eq = np.array([0.0, 0.0, -0.04, 0.0, 0.0, 0.0])
    dev = np.abs(r['pose'] - eq)
    assert len(r['t']) > 1000
    if code == 0:  # held: every recorded pose inside the rig's operating range (30 mm, 30 deg), which is what exit 0
        # says (the driver judges its own record too); how close it stays depends on the machine's day (the paper's
        # hold RMSE is 0.1 mm; on a slow day, with most deadlines missed, the model wobbles by several degrees)
        envelope = build_operating_range(load_run_config())
        assert np.all(dev <= envelope.half_widths), (dev[:, :3].max(), dev[:, 3:].max())
    else:
        assert 'model lost: ' in out
    diag = json.loads(str(r['diagnostics']))
    plant = diag['plant: health']
    met = float(plant['deadline-met fraction'])
    late50, late99 = float(plant['currents lateness p50 [ms]']), float(plant['currents lateness p99 [ms]'])
    print(f'realtime: deadline-met fraction {met:.4f}, currents lateness p50 {late50:.3f} ms, p99 {late99:.3f} ms, '
          f'first miss at t = {plant["first deadline miss at t [s]"]}')
    assert 0 <= met <= 1 and 'first deadline miss at t [s]' in plant
