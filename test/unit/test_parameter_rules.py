"""
Every ``-p`` checked alone, whether or not a parameter file comes with it (entry, rcl_yaml).

rcl keeps a ``-p`` of another type than a file's value beside it, and rclpy hands the node the
file's, in either order: the node never saw ``-p axes:=[x]`` beside ``--params-file``. The
checks read each value with rcl's own parser (`rcl_yaml.parse_value`);
test/integration/test_parameter_rules_rcl.py compares that with what rclpy hands a node.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from dob_control.controller.params import TABLE as CONTROLLER
from dob_control.experiments.identification_params import TABLE as IDENTIFICATION
from dob_control.ros import command_line, rcl_errors
CONFIG = str(Path(__file__).resolve().parents[2] / 'config' / 'dob_proposed.yaml')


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
    lines = {command_line.parameter_rule_problem(_argv(*ros), 'dob_controller', CONTROLLER)
             for ros in (['-p', rule], file + ['-p', rule], ['-p', rule] + file)}
    assert len(lines) == 1, lines
    line = lines.pop()
    assert line is not None and words in line, line


@pytest.mark.parametrize('rule', ['axes:=[true,false,true]', 'q_cutoff_hz:=15.0',
                                  'nominal_model:=reduced', 'other_node:tau_n:=abc',
                                  'use_sim_time:=false'])
def test_a_right_p_or_another_nodes_passes(rule):
    assert command_line.parameter_rule_problem(_argv('-p', rule), 'dob_controller',
                                               CONTROLLER) is None


def test_the_identification_table_is_checked_too():
    line = command_line.parameter_rule_problem(['identification', '--ros-args', '-p', 'axes:=[x]'],
                                               'identification', IDENTIFICATION)
    assert line.startswith('parameter axes: [x] is string_array'), line


def test_a_p_replaced_by_a_later_file_is_named():
    argv = _argv('-p', 'tau_n:=0.03', '-p', 'kin:=400.0', '--params-file',
                 CONFIG)
    warnings = command_line.replaced_rule_warnings(argv, 'dob_controller')
    assert len(warnings) == 1 and 'tau_n:=0.03' in warnings[0] and 'dob_proposed.yaml' in \
        warnings[0], warnings                   # the file sets tau_n, not kin
    assert command_line.replaced_rule_warnings(_argv('--params-file', CONFIG,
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
        assert command_line.parameter_rule_problem(['identification', '--ros-args', '-p', rule],
                                                   'identification', IDENTIFICATION) is None, rule
