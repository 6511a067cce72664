"""
Every ``-p`` checked alone, whether or not a parameter file comes with it (entry, rcl_yaml).

rcl keeps a ``-p`` of another type than a file's value beside it, and rclpy hands the node the
file's, in either order: the node never saw ``-p axes:=[x]`` beside ``--params-file``. The
checks read each value with rcl's own parser (`rcl_yaml.parse_value`; test/unit/
test_parameter_rules.py); these tests compare that with what rclpy really hands a node (a
throw-away node of this process, a DDS participant).
"""
from __future__ import annotations

import pytest

from dob_control.ros.rcl_yaml import parse_value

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


@pytest.mark.parametrize('file_first', [True, False])
def test_rcl_hands_the_node_the_file_value_beside_a_p_of_another_type(tmp_path, file_first):
    """The premise of the check: without it the node starts on the file's value."""
    f = tmp_path / 'p.yaml'
    f.write_text('/**:\n  ros__parameters:\n    axes: [true, true, true]\n    tau_n: 0.05\n')
    args = [['--params-file', str(f)], ['-p', 'axes:=[x]', '-p', 'tau_n:=abc']]
    got = _overrides(tmp_path, *(args[0] + args[1] if file_first else args[1] + args[0]))
    assert got['axes'] == ('BOOL_ARRAY', [True, True, True])
    assert got['tau_n'] == ('DOUBLE', 0.05)
