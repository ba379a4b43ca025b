"""The launcher's params pre-check against rcl itself: each form of a parameter file fed to a real rclpy node
(``--params-file``, the plant's declared parameters through ParameterSet) and to the pre-check.

A file the pre-check passes starts the node with exactly the values the pre-check read; a file a node refuses is
refused by the pre-check too.  Where the pre-check is stricter on purpose (a key no node declares, a section no
node matches), the node shows why: it starts and silently ignores the value.
"""
from __future__ import annotations

import math

import pytest
import rclpy
from msbs_core.errors import ConfigError, MsbsError
from msbs_ros.launch.graph import declared_parameters, parameter_specs
from msbs_ros.launch.params_file import check_params_file, check_params_values, rcl_scalar
from msbs_ros.nodes import plant
from msbs_ros.nodes.base import common_params
from msbs_ros.params import ParameterSet
from rclpy.node import Node

POSE = '[0.0, 0.0, -0.04, 0.0, 0.0, 0.0]'


def _file(section: str, body: str) -> str:
    """``section`` may be nested ('rig2/plant' written as two mapping levels with ' > ')."""
    levels = section.split(' > ')
    lines = [f'{"  " * i}{name}:' for i, name in enumerate(levels)]
    lines.append(f'{"  " * len(levels)}ros__parameters:')
    lines += [f'{"  " * (len(levels) + 1)}{line}' for line in body.splitlines()]
    return '\n'.join(lines) + '\n'


#: (section as written, node namespace, parameter lines, expected: 'ok' | 'refused' | 'ignored' (stricter))
CASES = {
    'exact name': ('plant', '', 'diagnostics_period: 2.5', 'ok'),
    'absolute name': ('/plant', '', 'diagnostics_period: 2.5', 'ok'),
    'wildcard /**': ('/**', '', 'diagnostics_period: 2.5', 'ok'),
    'wildcard /**/node': ('/**/plant', '', 'diagnostics_period: 2.5', 'ok'),
    '/**/node in a namespace': ('/**/plant', 'rig2', 'diagnostics_period: 2.5', 'ok'),
    'namespaced /ns/node': ('/rig2/plant', 'rig2', 'diagnostics_period: 2.5', 'ok'),
    'nested namespace': ('rig2 > plant', 'rig2', 'diagnostics_period: 2.5', 'ok'),
    'nested two levels': ('a > b > plant', 'a/b', 'diagnostics_period: 2.5', 'ok'),
    'namespace wildcard /ns/*': ('/rig2/*', 'rig2', 'diagnostics_period: 2.5', 'ok'),
    '/** nested over node': ('/** > plant', '', 'diagnostics_period: 2.5', 'ok'),
    'one-level wildcard /*/node': ('/*/plant', 'rig2', 'diagnostics_period: 2.5', 'ok'),
    'one-level wildcard needs a level': ('/*/plant', '', 'diagnostics_period: 2.5', 'ignored'),
    'yes is a bool': ('plant', '', 'wait_for_driver: yes', 'ok'),
    'hex integer': ('plant', '', 'substeps: 0x3', 'ok'),
    'octal integer': ('plant', '', 'substeps: 010', 'ok'),
    'exponent without a point': ('plant', '', 'diagnostics_period: 2e0', 'ok'),
    'double array': ('plant', '', f'initial_pose: {POSE}', 'ok'),
    'string choice': ('plant', '', 'mode: lockstep', 'ok'),
    'int for a double': ('plant', '', 'diagnostics_period: 2', 'refused'),
    'int for a double under /**': ('/**', '', 'diagnostics_period: 2', 'refused'),
    'double for an int': ('plant', '', 'substeps: 3.0', 'refused'),
    'quoted number': ('plant', '', 'diagnostics_period: "2.5"', 'refused'),
    'out of range': ('plant', '', 'diagnostics_period: 1000.0', 'refused'),
    'out of range under /**/node': ('/**/plant', '', 'substeps: 0', 'refused'),
    'infinite': ('plant', '', 'diagnostics_period: .inf', 'refused'),
    'nan': ('plant', '', 'diagnostics_period: .nan', 'refused'),
    'int overflow becomes a double': ('plant', '', 'clock_every: 99999999999999999999', 'refused'),
    'not a choice': ('plant', '', 'mode: fast', 'refused'),
    'int for a string': ('plant', '', 'mode: 1', 'refused'),
    'null is a string': ('plant', '', 'mode: null', 'refused'),
    'integer array for doubles': ('plant', '', 'initial_pose: [0, 0, 0, 0, 0, 0]', 'refused'),
    'mixed list': ('/**', '', 'initial_pose: [0, 0.0, 0.0, 0.0, 0.0, 0.0]', 'refused'),
    'empty list': ('plant', '', 'initial_pose: []', 'refused'),
    'short array': ('plant', '', 'initial_pose: [0.0, 0.0, 0.0]', 'refused'),
    'alias': ('/**', '', 'diagnostics_period: &p 2.5\ncontrol_rate: *p', 'refused'),
    'empty value': ('plant', '', 'diagnostics_period:', 'refused'),
    'typo under /**': ('/**', '', 'diagnostics_perod: 2.5', 'ignored'),
    'typo under the node': ('plant', '', 'diagnostics_perod: 2.5', 'ignored'),
    'section for another namespace': ('/other/plant', '', 'diagnostics_period: 2.5', 'ignored'),
    'name without the namespace': ('plant', 'rig2', 'diagnostics_period: 2.5', 'ignored'),
}

SPECS = (*common_params(), *plant.specs())


def _node_outcome(path, namespace: str, domain_id: int) -> tuple[str, dict]:
    """'ok' with the node's parameter values, or 'refused' (rcl, rclpy or ParameterSet stopped it)."""
    ctx = rclpy.Context()
    try:
        rclpy.init(context=ctx, domain_id=domain_id, args=['t', '--ros-args', '--params-file', str(path)])
    except Exception:
        return 'refused', {}
    node = None
    try:
        node = Node('plant', namespace=namespace or None, context=ctx)
        values = ParameterSet(node, SPECS).values
        return 'ok', dict(values)
    except (MsbsError, rclpy.exceptions.InvalidParameterTypeException,
            rclpy.exceptions.InvalidParameterValueException):
        return 'refused', {}
    finally:
        if node is not None:
            node.destroy_node()
        ctx.try_shutdown()


def _precheck(path, namespace: str) -> tuple[str, list[str]]:
    try:
        problems = check_params_file(path, declared_parameters(), namespace) or check_params_values(
            path, parameter_specs(), namespace)
    except ConfigError as exc:
        return 'refused', [str(exc)]
    return ('refused' if problems else 'ok'), problems


@pytest.mark.parametrize('case', sorted(CASES))
def test_precheck_accepts_what_rcl_and_the_node_accept(case, tmp_path, domain_id, monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    section, namespace, body, expected = CASES[case]
    path = tmp_path / 'params.yaml'
    path.write_text(_file(section, body))
    node, values = _node_outcome(path, namespace, domain_id)
    pre, problems = _precheck(path, namespace)
    assert all('\n' not in p for p in problems)
    if expected == 'ignored':
        # stricter than rcl on purpose: the node starts and quietly keeps its default
        key = body.split(':')[0]
        assert node == 'ok' and pre == 'refused', (node, problems)
        assert key in values or values['diagnostics_period'] == 1.0, values
        assert any(key in p or 'matches no node' in p for p in problems), problems
        return
    assert node == expected, f'the node: {node}, expected {expected}'
    assert pre == node, f'pre-check {pre} ({problems}) but the node {node}'
    if pre == 'refused':
        assert problems and str(path) in problems[0], problems
        return
    key, text = body.split(':', 1)
    got = values[key]
    want = rcl_scalar(text.strip(), False) if not text.strip().startswith('[') else [float(v) for v in
                                                                                   text.strip()[1:-1].split(',')]
    assert got == want, (got, want)  # the node holds the value the pre-check read


def test_refusal_names_file_section_key_and_reason(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text(_file('/**', 'diagnostics_period: 2\ndiagnostics_perod: 2.0'))
    problems = check_params_file(path, declared_parameters())
    assert problems == [f"{path}: /**: diagnostics_perod: not a parameter of plant, laser_sensor, controller, "
                        "amplifier, experiment_driver, rig, scene, live_view (did you mean 'diagnostics_period'?)"]
    problems = check_params_values(path, parameter_specs())
    assert len(problems) == 8 and all('diagnostics_period' in p and 'integer' in p and '(line 3)' in p
                                      for p in problems), problems


SCALARS = [
    ('yes', True), ('Off', False), ('12', 12), ('-0x1F', -31), ('017', 15), ('08', 8.0), ('1e3', 1000.0),
    ('1_000', '1_000'), ('.5', 0.5), ('-.inf', -math.inf), ('inf', math.inf), ('1e999', '1e999'),
    ('9223372036854775807', 9223372036854775807), ('9223372036854775808', 9.223372036854776e18),
    ('null', 'null'), ('~', '~'), ('0x1p3', 8.0), ('abc', 'abc'), ('1e-400', '1e-400'), ('+7', 7),
]


def test_scalars_are_typed_as_rcl_types_them(tmp_path, domain_id, monkeypatch):
    """Every scalar form read by a real node (parameters declared from the overrides) and by rcl_scalar."""
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    path = tmp_path / 'scalars.yaml'
    path.write_text(_file('/**', '\n'.join(f'v{i}: {text}' for i, (text, _) in enumerate(SCALARS))
                          + '\nquoted: "12"'))
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id, args=['t', '--ros-args', '--params-file', str(path)])
    node = Node('scalars', context=ctx, automatically_declare_parameters_from_overrides=True)
    try:
        for i, (text, value) in enumerate(SCALARS):
            got = node.get_parameter(f'v{i}').value
            mine = rcl_scalar(text, False)
            assert type(got) is type(mine) is type(value), (text, got, mine)
            assert got == mine == value or (isinstance(value, float) and math.isnan(value)), (text, got, mine)
        assert node.get_parameter('quoted').value == rcl_scalar('12', True) == '12'
    finally:
        node.destroy_node()
        ctx.try_shutdown()
