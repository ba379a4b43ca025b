"""Every ``-p`` value the launcher passes reaches the node with the type the node declares, whatever its characters.

rcl reads ``-p name:=VALUE`` as YAML: ``12345`` arrives as an integer, ``12e4`` as a double, ``true`` as a bool,
so a run id of digits (one in about 750 of the launcher's random ones) killed the nodes that declare it a string.
"""
from __future__ import annotations

import subprocess
import sys

import pytest
from msbs_ros.launch.graph import LaunchOptions, graph_processes, node_ros_args, ros_arg_value
from msbs_testing.graph import Launch, ros_env

#: text that YAML would type as something other than the string itself, or that a command line could misread
HOSTILE = ['12345', '1234567890123456', '12e4', '1234567890123e45', 'true', 'False', 'null', '~', '0x1F', '0o17',
           '-1', '-x', '.inf', '.nan', '', "it's", 'a b', '[1, 2]', '{a: 1}', '#x', 'a:b', '"q"', 'yes', '\u00e9']


def rcl_value(args: list[str], name: str, default):
    """What a node declaring ``name`` with ``default`` gets from ``args`` through rcl (a throwaway context)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=['t', *args], signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node('run_id_probe', context=ctx, start_parameter_services=False)
        try:
            return node.declare_parameter(name, default).value
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_every_string_reaches_the_node_as_that_string():
    for text in HOSTILE:
        assert rcl_value(['--ros-args', '-p', f'run_id:={ros_arg_value(text)}'], 'run_id', 'x') == text, text
    assert rcl_value(['--ros-args', '-p', f'flag:={ros_arg_value(False)}'], 'flag', True) is False
    assert rcl_value(['--ros-args', '-p', f'n:={ros_arg_value(7)}'], 'n', 1) == 7
    assert rcl_value(['--ros-args', '-p', f'x:={ros_arg_value(2.0)}'], 'x', 1.0) == 2.0


@pytest.mark.parametrize('run_id', ['12345', '0000000000000000', '12345678901234e5', 'true', '-x'])
def test_the_launchers_run_id_reaches_every_node_as_a_string(run_id):
    specs, _ = graph_processes(LaunchOptions(mode='lockstep', experiment='hold', duration=1.0, run_id=run_id,
                                             domain_id=3))
    carrying = 0
    for spec in specs:
        argv = spec.argv
        for i, a in enumerate(argv):
            if a == '-p' and argv[i + 1].startswith('run_id:='):
                carrying += 1
                assert rcl_value(['--ros-args', '-p', argv[i + 1]], 'run_id', 'x') == run_id, spec.name
    assert carrying >= 4  # plant, amplifier, scene, driver


def test_node_ros_args_types_every_override():
    args = node_ros_args('plant', LaunchOptions(mode='lockstep', seed=5), {'run_id': '00', 'rtf': 1.0,
                                                                           'wait_for_driver': True})
    assert "run_id:='00'" in args and 'rtf:=1.0' in args and 'wait_for_driver:=true' in args
    assert "mode:='lockstep'" in args


@pytest.mark.graph
@pytest.mark.parametrize('value', ['12345', '12e4', 'true', '0x1F'])
def test_the_node_itself_refuses_a_mistyped_value_in_one_line(value, domain_id, tmp_path):
    proc = subprocess.run([sys.executable, '-m', 'msbs_ros.nodes.plant', '--ros-args', '-p', f'run_id:={value}'],
                          env=ros_env(domain_id, HOME=str(tmp_path)), cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert 'Traceback' not in proc.stderr
    errors = [ln for ln in proc.stderr.splitlines() if 'error' in ln]
    assert len(errors) == 1 and 'run_id' in errors[0] and "run_id:='VALUE'" in errors[0], proc.stderr


@pytest.mark.parametrize('value', ['12345', '12e4', 'true', '0x1F'])
def test_msbs_run_refuses_a_mistyped_value_before_the_node_starts(value, capsys):
    from msbs_ros.cli import main

    assert main(['run', 'plant', '--ros-args', '-p', f'run_id:={value}']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"-p \"run_id:='{value}'\"" in err[0], err


@pytest.mark.graph
def test_a_launch_with_a_run_id_of_digits_runs(domain_id, tmp_path):
    with Launch('--mode', 'lockstep', '--experiment', 'hold', '--duration', '0.3', '--run-id', '12345',
                '--no-scene', domain_id=domain_id, cwd=tmp_path) as launch:
        code, out = launch.wait(timeout=240)
    assert code == 0, out[-3000:]
    assert 'InvalidParameterTypeException' not in out and 'Traceback' not in out
