"""
Every ``-p`` checked alone, whether or not a parameter file comes with it (entry, rcl_yaml).

rcl keeps a ``-p`` of another type than a file's value beside it, and rclpy hands the node the
file's, in either order: the node never saw ``-p axes:=[x]`` beside ``--params-file``. The
checks read each value with rcl's own parser (`rcl_yaml.parse_value`); the tests marked ros
compare that with what rclpy really hands a node.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from dob_control.controller.params import TABLE as CONTROLLER
from dob_control.experiments.identification_params import TABLE as IDENTIFICATION
from dob_control.ros import rcl_errors
from dob_control.ros.command_line import parameter_rule_problem, replaced_rule_warnings
from dob_control.ros.rcl_yaml import parse_value

CONFIG = str(Path(__file__).resolve().parents[1] / 'config' / 'dob_proposed.yaml')
VALUES = ['[x]', 'abc', '10', '-1', '10.0', '1e6', "'10'", '"x"', 'true', 'y', 'Off',
          '[true,false,false]', '[1,2]', '[1.5,2.5]', '[a, b]', '0x1F', '010', '.inf', 'nan',
          '99999999999999999999', '~']


def _overrides(tmp_path, *rules_and_files):
    """Return what rclpy hands a node for this ROS section (a throw-away context and node)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    ctx = Context()
    rclpy.init(args=['x', '--ros-args', *rules_and_files], context=ctx)
    try:
        node = Node('dob_controller', context=ctx)
        try:
            return {k: (p.type_.name, p.value) for k, p in node._parameter_overrides.items()}
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


_RCLPY_NAMES = {'bool': 'BOOL', 'int': 'INTEGER', 'double': 'DOUBLE', 'string': 'STRING',
                'bool_array': 'BOOL_ARRAY', 'int_array': 'INTEGER_ARRAY',
                'double_array': 'DOUBLE_ARRAY', 'string_array': 'STRING_ARRAY'}


def _same(a, b) -> bool:
    return a == b or (a != a and b != b)            # nan


@pytest.mark.ros
def test_parse_value_reads_what_rclpy_hands_the_node(tmp_path):
    rules = []
    for i, text in enumerate(VALUES):
        rules += ['-p', f'v{i}:={text}']
    got = _overrides(tmp_path, *rules)
    for i, text in enumerate(VALUES):
        kind, value = parse_value(text)
        rtype, rvalue = got[f'v{i}']
        assert _RCLPY_NAMES[kind] == rtype, (text, kind, rtype)
        ours = value if isinstance(value, list) else [value]
        theirs = list(rvalue) if isinstance(value, list) else [rvalue]
        assert len(ours) == len(theirs), (text, value, rvalue)
        assert all(_same(a, b) for a, b in zip(ours, theirs)), (text, value, rvalue)


@pytest.mark.ros
@pytest.mark.parametrize('file_first', [True, False])
def test_rcl_hands_the_node_the_file_value_beside_a_p_of_another_type(tmp_path, file_first):
    """The premise of the check: without it the node starts on the file's value."""
    f = tmp_path / 'p.yaml'
    f.write_text('/**:\n  ros__parameters:\n    axes: [true, true, true]\n    tau_n: 0.05\n')
    args = [['--params-file', str(f)], ['-p', 'axes:=[x]', '-p', 'tau_n:=abc']]
    got = _overrides(tmp_path, *(args[0] + args[1] if file_first else args[1] + args[0]))
    assert got['axes'] == ('BOOL_ARRAY', [True, True, True])
    assert got['tau_n'] == ('DOUBLE', 0.05)


def _argv(*ros):
    return ['dob_controller', '--ros-args', *ros]


@pytest.mark.parametrize('rule,words', [
    ('axes:=[x]', 'parameter axes: [x] is string_array, axes is bool_array (3 booleans for '
                  'x, y, z, e.g. -p axes:=[true,false,false])'),
    ('q_cutoff_hz:=abc', 'parameter q_cutoff_hz: abc is string, q_cutoff_hz is double'),
    ('q_cutoff_hz:=10', 'parameter q_cutoff_hz: 10 is integer, q_cutoff_hz is double '
                        '(write 10.0)'),
    ('tau_n:=abc', 'parameter tau_n: abc is string, tau_n is double'),
    ('tau_n:=2.0', 'parameter tau_n: 2.0 is outside the allowed range 0.0 .. 1.0'),
    ('tau_n:=0.0', 'tau_n = 0 s: must be > 0'),
    ('nominal_model:=fourth', "invalid start-up parameters: nominal_model = 'fourth': unknown"),
    ('use_sim_time:=abc', 'parameter use_sim_time: abc is string, use_sim_time is bool'),
    ('dob_controller:tau_n:=abc', 'parameter tau_n: abc is string'),
])
def test_a_wrong_p_is_refused_alike_with_or_without_a_file_in_either_order(rule, words):
    file = ['--params-file', CONFIG]
    lines = {parameter_rule_problem(_argv(*ros), 'dob_controller', CONTROLLER)
             for ros in (['-p', rule], file + ['-p', rule], ['-p', rule] + file)}
    assert len(lines) == 1, lines
    line = lines.pop()
    assert line is not None and words in line, line


@pytest.mark.parametrize('rule', ['axes:=[true,false,true]', 'q_cutoff_hz:=15.0',
                                  'nominal_model:=reduced', 'other_node:tau_n:=abc',
                                  'use_sim_time:=false'])
def test_a_right_p_or_another_nodes_passes(rule):
    assert parameter_rule_problem(_argv('-p', rule), 'dob_controller', CONTROLLER) is None


def test_the_identification_table_is_checked_too():
    line = parameter_rule_problem(['identification', '--ros-args', '-p', 'axes:=[x]'],
                                  'identification', IDENTIFICATION)
    assert line.startswith('parameter axes: [x] is string_array'), line


def test_a_p_replaced_by_a_later_file_is_named():
    argv = _argv('-p', 'tau_n:=0.03', '-p', 'kin:=400.0', '--params-file',
                 CONFIG)
    warnings = replaced_rule_warnings(argv, 'dob_controller')
    assert len(warnings) == 1 and 'tau_n:=0.03' in warnings[0] and 'dob_proposed.yaml' in \
        warnings[0], warnings                   # the file sets tau_n, not kin
    assert replaced_rule_warnings(_argv('--params-file', CONFIG,
                                  '-p', 'tau_n:=0.03'), 'dob_controller') == []


def test_a_mixed_boolean_list_is_answered_with_the_parameters_form():
    """Answer [x,y] (rcl: y is a boolean) with booleans; quoted, it is refused as string_array."""
    from rclpy.utilities import remove_ros_args
    with pytest.raises(Exception) as err:
        remove_ros_args(_argv('-p', 'axes:=[x,y]'))
    line = rcl_errors.ros_args_message(err.value, CONTROLLER)
    assert 'e.g. -p axes:=[true,false,false]' in line and 'quote' not in line, line
    assert 'quote strings' in rcl_errors.ros_args_message(err.value)      # no table: as before


def test_a_dynamically_typed_parameter_is_left_to_its_node():
    """Leave identification's poses to its node: it turns [1,4] into names, refuses [9]."""
    for rule in ('poses:=[1,4]', 'poses:=[9]', 'poses:=2'):
        assert parameter_rule_problem(['identification', '--ros-args', '-p', rule],
                                      'identification', IDENTIFICATION) is None, rule
