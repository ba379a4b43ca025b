"""Declared parameters (type, description, range, rejection with reason, run-time change hook) and /diagnostics."""
from __future__ import annotations

import pytest
import rclpy
from msbs_core.errors import ConfigError
from msbs_ros.diagnostics import ERROR, OK, WARN, NodeHealth, Window, status_values
from msbs_ros.launch.params_file import check_params_file
from msbs_ros.params import ParameterSet, ParamSpec
from rcl_interfaces.msg import ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter

SPECS = (
    ParamSpec('gain', 2.0, 'a gain', '1/s', bounds=(0.0, 10.0), runtime=True),
    ParamSpec('rate', 1000, 'a rate', 'Hz', bounds=(1, 10_000)),
    ParamSpec('kp', [1.0, 2.0, 3.0], 'three gains', bounds=(0.0, 100.0), length=3, runtime=True),
    ParamSpec('mode', 'a', 'a mode', choices=('a', 'b'), runtime=True),
)


@pytest.fixture
def node(domain_id):
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id, args=['x', '--ros-args', '-p', 'rate:=500'])
    n = Node('param_test', context=ctx)
    yield n
    n.destroy_node()
    rclpy.shutdown(context=ctx)


def test_declared_with_type_description_range(node):
    ps = ParameterSet(node, SPECS)
    assert ps['rate'] == 500  # command line override
    d = node.describe_parameter('gain')
    assert d.type == ParameterType.PARAMETER_DOUBLE
    assert '1/s' in d.description
    assert d.floating_point_range[0].to_value == 10.0
    assert node.describe_parameter('rate').integer_range[0].from_value == 1
    assert node.describe_parameter('rate').read_only


def test_bad_values_rejected_with_reason_old_value_kept(node):
    changes = []
    ps = ParameterSet(node, SPECS, on_change=changes.append)
    r = node.set_parameters([Parameter('gain', value=11.0)])[0]
    assert not r.successful and 'gain' in r.reason
    assert node.get_parameter('gain').value == 2.0
    r = node.set_parameters([Parameter('kp', value=[1.0, -1.0, 1.0])])[0]
    assert not r.successful and '-1.0' in r.reason
    r = node.set_parameters([Parameter('kp', value=[1.0, 1.0])])[0]
    assert not r.successful and 'expected 3' in r.reason
    r = node.set_parameters([Parameter('mode', value='c')])[0]
    assert not r.successful
    r = node.set_parameters([Parameter('rate', value=10)])[0]
    assert not r.successful and 'read-only' in r.reason
    assert ps.rejected >= 3  # the range of gain is enforced by rclpy itself, before the callback
    assert changes == []
    r = node.set_parameters([Parameter('gain', value=3.5)])[0]
    assert r.successful
    assert changes == [{'gain': 3.5}] and ps['gain'] == 3.5


def test_cross_parameter_check(node):
    def no_big_product(values):
        return 'gain * kp[0] too large' if values['gain'] * values['kp'][0] > 20 else None
    ParameterSet(node, SPECS, validate_all=no_big_product)
    r = node.set_parameters_atomically([Parameter('gain', value=9.0), Parameter('kp', value=[3.0, 1.0, 1.0])])
    assert not r.successful and 'too large' in r.reason


def test_bad_initial_value_is_config_error(domain_id):
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id, args=['x', '--ros-args', '-p', 'kp:=[1.0, 2.0]'])
    n = Node('param_test2', context=ctx)
    try:
        with pytest.raises(ConfigError, match='kp'):
            ParameterSet(n, SPECS)
    finally:
        n.destroy_node()
        rclpy.shutdown(context=ctx)


def test_params_file_check(tmp_path):
    f = tmp_path / 'p.yaml'
    f.write_text('controller:\n  ros__parameters:\n    gains:\n      kp: [1.0]\n    typo: 1\nnobody:\n'
                 '  ros__parameters: {a: 1}\n')
    problems = check_params_file(f, {'controller': ['gains.kp'], 'plant': []})
    assert any('typo' in p for p in problems) and any('nobody' in p for p in problems)
    assert not any('gains.kp' in p for p in problems)
    f.write_text('- a list\n')
    with pytest.raises(ConfigError):
        check_params_file(f, {})


def test_health_keeps_worst_level_until_published():
    h = NodeHealth('plant')
    h.set_level(OK, 'running')
    h.count('steps', 3)
    h.set_level(ERROR, 'touchdown')
    h.set_level(OK, 'running')
    msg = h.to_msg(5)
    assert msg.status[0].level == ERROR and 'touchdown' in msg.status[0].message
    assert status_values(msg.status[0])['steps'] == '3'
    assert h.to_msg(6).status[0].level == OK
    h.set_level(WARN, 'late')
    assert h.to_msg(7).status[0].level == WARN


def test_a_warn_still_standing_at_a_report_keeps_its_reason_in_the_next():
    """A level that stands across a report and is then cleared is reported once more with its own reason (it
    was once reported as '' + ' (since last report; now: ...)')."""
    h = NodeHealth('plant')
    h.set_level(WARN, 'waiting for the graph to match')
    assert h.to_msg(1).status[0].message == 'waiting for the graph to match'
    h.set_level(OK, 'running (lockstep)')
    status = h.to_msg(2).status[0]
    assert status.level == WARN
    assert status.message == 'waiting for the graph to match (since last report; now: running (lockstep))'
    status = h.to_msg(3).status[0]
    assert (status.level, status.message) == (OK, 'running (lockstep)')


def test_window_percentiles():
    w = Window(size=100)
    for v in range(1000):
        w.add(v)
    assert len(w) == 100 and w.count == 1000
    assert w.percentile(50) == pytest.approx(949.5)
    assert 'lat p99 [ms]' in w.summary('lat', 1e3, 'ms')


def test_current_limit_set_at_the_amplifier_reaches_the_allocation(domain_id):
    """One source of the coil current limit: the rig file's max_current by default; a run-time change of the
    amplifier's ``limit`` reaches the amplifier model and the controller's allocation alike."""
    import time

    from msbs_core.sim.builders import current_limit
    from msbs_ros.node_defaults import run_config
    from msbs_ros.nodes.amplifier import AmplifierNode
    from msbs_ros.nodes.controller import ControllerNode
    from rclpy.executors import SingleThreadedExecutor

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id, args=['x', '--ros-args', '-p', 'mode:=lockstep'])
    amp = AmplifierNode(context=ctx)
    ctl = ControllerNode(context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(amp)
    ex.add_node(ctl)
    try:
        default = current_limit(run_config())
        assert amp.amplifier.limit == default and ctl.controller.allocator.limit == default
        assert amp.set_parameters([Parameter('limit', value=5.0)])[0].successful
        deadline = time.monotonic() + 20
        while ctl.controller.allocator.limit != 5.0 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        assert amp.amplifier.limit == 5.0 and ctl.controller.allocator.limit == 5.0
    finally:
        amp.destroy_node()
        ctl.destroy_node()
        rclpy.shutdown(context=ctx)
