"""rcl's and rclpy's errors about a command line or a parameter, as one line a user can act on."""
from __future__ import annotations

import ast
import re

from dob_control.ros.command_line import _form, _rclpy_type


_RCL_TAIL = re.compile(r',? at /\S+:\d+.*$', re.S)


_RULE = re.compile(r"Couldn't parse parameter override rule: '(?:-p )?([^']*)'\. Error: (.*)",
                   re.S)


_FILE = re.compile(r"Couldn't parse params file: '--params-file ([^']*)'\. Error: (.*)", re.S)


_BOOL_WORDS = ('y', 'n', 'yes', 'no', 'on', 'off', 'true', 'false')


def _clean(text: str) -> str:
    text = _RCL_TAIL.sub('', str(text)).strip()
    return ' '.join(text.split()).rstrip('.')


def ros_args_message(err, table=None) -> str:
    """
    One line (without the program name) for an rclpy argument-parsing error.

    With the node's `table` (a `dob_control.common.parameter_table.ParameterTable`), a ``-p`` that
    mixes booleans and strings is answered with the form the parameter takes: booleans
    (``-p axes:=[true,false,false]``) or quoted strings.
    """
    if type(err).__name__ == 'UnknownROSArgsError':
        raw = err.args[0] if err.args else []
        if isinstance(raw, str):          # rclpy passes the list's repr
            try:
                raw = ast.literal_eval(raw)
            except (ValueError, SyntaxError):
                raw = [raw]
        args = ' '.join(str(a) for a in raw)
        return (f'unknown ROS argument(s) after --ros-args: {args} (node options go before '
                '--ros-args; see --help)')
    text = str(err)
    m = _RULE.search(text)
    if m:
        rule, why = m.group(1), _clean(m.group(2))
        name, _, value = rule.partition(':=')
        if value.strip() == '':
            return (f'parameter {name}: -p {rule} has no value; write one after := (an empty '
                    f"string is -p \"{name}:=''\")")
        hint = ''
        items = [v.strip() for v in value.strip().strip('[]').split(',')]
        row = table[name] if table is not None and name in table else None
        if any(v.lower() in _BOOL_WORDS for v in items):
            quoted = ','.join(f"'{v}'" for v in items)
            hint = (f'; bare {"/".join(_BOOL_WORDS[:4])}/... are booleans to rcl: quote '
                    f'strings, e.g. -p "{name}:=[{quoted}]"')
            if row is not None and row.scalar_type == 'bool':
                hint = f'; {name} is {_form(row)}'
            elif row is not None and row.scalar_type != 'string':
                hint = f'; {name} is {_rclpy_type(row.type)}' + (
                    f' ({row.allowed_text()})' if row.allowed_text() else '')
        return f'parameter {name}: cannot parse -p {rule} ({why}){hint}'
    m = _FILE.search(text)
    if m:
        return (f'--params-file {m.group(1)} is not a ROS 2 parameter file '
                f'({_clean(m.group(2))})')
    return f'bad ROS arguments: {_clean(text)}'


_RANGE = re.compile(r'out of range\.? Min: (\S+), Max: (\S+), value: (\S+)')   # double, integer


_TYPE = re.compile(r"to '(.*)' of type '(?:Type\.)?(\w+)', expecting type '(?:Type\.)?(\w+)'")


def parameter_exception_message(err) -> str:
    """
    One line for rclpy's refusal of a start-up value (the reason, the value, what is allowed).

    rclpy words a descriptor's range check as 'Invalid parameter value (...) for parameter.
    Reason: Parameter NAME out of range Min: A, Max: B, value: V' and a type mismatch as
    'Trying to set parameter ... of type INTEGER, expecting type DOUBLE'; a user needs the
    name, the value and the allowed range (an integer written for a double: the decimal point).
    Unrecognised wordings are passed on cleaned.
    """
    text, _, name = _clean(str(err)).rpartition(': ')    # rclpy appends ': NAME'
    if not text:
        text, name = name, '?'
    m = _RANGE.search(text)
    if m:
        low, high, value = m.groups()
        return f'parameter {name}: {value} is outside the allowed range {low} .. {high}'
    m = _TYPE.search(text)
    if m:
        value, got, want = m.groups()
        line = f'parameter {name}: {value} is {got.lower()}, {name} is {want.lower()}'
        if got == 'INTEGER' and want == 'DOUBLE':
            line += f' (write {value}.0)'
        return line
    reason = text.split('Reason: ', 1)[-1]
    return f'parameter {name}: {reason}'
