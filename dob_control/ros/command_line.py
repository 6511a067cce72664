"""
The node executables' command line, checked before anything starts: ``--help``, ``-p``, files.

`ros2 run dob_control <exe> --help` prints what the node does, its parameters and its exit
codes without starting ROS; everything after ``--ros-args`` goes to rclpy as usual. A bad
command line (an unknown ROS argument, a ``-p`` value rcl cannot parse, a ``--params-file``
that is missing or not a ROS 2 parameter file, a ``-p`` of an unknown name or with a value its
parameter refuses) is one line on stderr and exit status 2, before anything starts. Every
``-p`` is checked alone, its value as rcl's own parser reads it, whether or not a parameter
file comes with it: rcl would keep a ``-p`` of another type than the file's value beside it
and rclpy would start the node on the file's (`dob_control.ros.rcl_yaml`).
"""
from __future__ import annotations

import os

from dob_control.ros.exit_status import EXIT_CODES_HELP


def parameter_epilog(parameters) -> str:
    """
    Format parameter rows for --help, then the exit codes.

    A row is ``(name, default, unit, description, allowed, read_only)``: what the node's
    descriptors declare (``allowed`` the range or choices as text, '' for any). Every node
    writes its unit the same way, ``[unit]``.
    """
    lines = []
    if parameters:
        width = max(len(p[0]) for p in parameters)
        lines.append('parameters (set at start with --ros-args -p NAME:=VALUE or --params-file '
                     'FILE; those not marked read-only also at run time with ros2 param set):')
        for name, default, unit, text, allowed, read_only in parameters:
            unit = f' [{unit}]' if unit else ''
            facts = [f'default: {_plain(default)}'] + ([f'allowed: {allowed}'] if allowed
                                                       else [])
            if read_only:
                facts.append('read-only')
            lines.append(f"  {name:<{width}}  {text}{unit} ({'; '.join(facts)})")
        lines.append('')
    lines.append(EXIT_CODES_HELP)
    return '\n'.join(lines)


def _plain(value) -> str:
    """Write a default as a user writes it on the command line (true, [1.0, 2.0], 'text')."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_plain(v) for v in value) + ']'
    return repr(value) if isinstance(value, str) else str(value)


def allowed_range(low, high, unit: str = '') -> str:
    """``'0.001 .. 10 s'``: an inclusive range as --help writes it ('' when there is none)."""
    if low is None:
        return ''

    def num(v):
        return str(v) if isinstance(v, int) else f'{v:g}'
    return f'{num(low)} .. {num(high)} {unit}'.rstrip()


def ros_section(argv) -> list[str]:
    """Return the arguments rcl reads: after each ``--ros-args`` up to ``--`` or the next one."""
    out, inside = [], False
    for a in argv:
        if a == '--ros-args':
            inside = True
        elif a == '--' and inside:
            inside = False
        elif inside:
            out.append(a)
    return out


def params_file_problem(argv) -> str | None:
    """
    One line about the first unreadable ``--params-file`` of ``argv``, else None.

    A file that YAML reads but that holds no ``ros__parameters`` is refused here (rcl ignores
    it); whether any other content is a parameter file is for rcl to say.
    """
    ros = ros_section(argv)
    for i, a in enumerate(ros):
        if a != '--params-file':
            continue
        if i + 1 >= len(ros):
            return '--params-file needs a FILE after it'
        path = ros[i + 1]
        if not os.path.exists(path):
            return f'--params-file {path}: no such file'
        if not os.path.isfile(path):
            return f'--params-file {path}: not a regular file'
        if not os.access(path, os.R_OK):
            return f'--params-file {path}: not readable'
        if not _has_ros_parameters(path):
            # rcl reads a YAML scalar, or a mapping without ros__parameters, as no parameters
            # at all and starts the node on its defaults without a word
            return (f'--params-file {path} is not a ROS 2 parameter file (no '
                    '<node>: ros__parameters: {name: value} in it; see config/*.yaml)')
    return None


def _has_ros_parameters(path) -> bool:
    """Whether `path` holds a ``ros__parameters`` mapping (True when not YAML: rcl says)."""
    import yaml

    def walk(tree) -> bool:
        return isinstance(tree, dict) and any(
            (k == 'ros__parameters' and isinstance(v, dict)) or walk(v) for k, v in tree.items())
    try:
        with open(path, encoding='utf-8') as f:
            return walk(yaml.safe_load(f))
    except (yaml.YAMLError, UnicodeDecodeError, OSError):
        return True


def parameter_rules(argv) -> list[tuple[str, str, str, int]]:
    """
    Return ``(node, name, value, index)`` of every ``-p [NODE:]NAME:=VALUE`` (or ``--param``).

    In the ROS section of ``argv``, in order; ``node`` is '' when the rule names none (it then
    applies to every node, as rcl's ``/**``), ``index`` the rule's place in `ros_section`.
    """
    ros, out = ros_section(argv), []
    for i, a in enumerate(ros[:-1]):
        if a in ('-p', '--param') and ':=' in ros[i + 1]:
            target, _, value = ros[i + 1].partition(':=')
            node, _, name = target.rpartition(':')
            out.append((node, name, value, i + 1))
    return out


def rule_applies(node: str, node_name: str) -> bool:
    """Whether a rule's node part (`parameter_rules`) names a node called ``node_name``."""
    return node in ('', '/**', node_name, f'/{node_name}', f'/**/{node_name}')


def command_line_parameters(argv, node_name: str | None = None) -> list[str]:
    """Names given with ``-p NAME:=VALUE`` (or ``--param``) for ``node_name`` (None: any)."""
    return [name for node, name, _, _ in parameter_rules(argv)
            if node_name is None or rule_applies(node, node_name)]


def file_parameters(argv, node_name: str) -> list[str]:
    """
    Parameter names that the ``--params-file`` files of ``argv`` give a node called ``node_name``.

    Under the keys that match it whatever its namespace (``/**``, ``node_name``,
    ``/**/node_name``, ``/node_name``); nested mappings as dotted names. Unreadable files are
    rcl's to report.
    """
    ros = ros_section(argv)
    return [name for i, a in enumerate(ros[:-1]) if a == '--params-file'
            for name in _names_in_file(ros[i + 1], node_name)]


def _names_in_file(path, node_name: str) -> list[str]:
    """Return the parameter names one parameter file gives ``node_name`` ([]: unreadable)."""
    import yaml
    names = []
    keys = ('/**', node_name, f'/{node_name}', f'/**/{node_name}')

    def walk(prefix, tree):
        for k, v in tree.items():
            if isinstance(v, dict):
                walk(f'{prefix}{k}.', v)
            else:
                names.append(f'{prefix}{k}')
    try:
        with open(path, encoding='utf-8') as f:
            doc = yaml.safe_load(f)
    except Exception:  # noqa: BLE001 - rcl reports the file
        return names
    for key in keys:
        section = doc.get(key) if isinstance(doc, dict) else None
        if isinstance(section, dict) and isinstance(section.get('ros__parameters'), dict):
            walk('', section['ros__parameters'])
    return names


def unknown_parameter_problem(argv, prog: str, known) -> tuple[str | None, list[str]]:
    """
    Check the parameter names of ``argv`` against the node's ``known`` ones.

    Returns (one line refusing the first unknown ``-p`` name, or None; warning lines for
    unknown names in its parameter files). rcl and rclpy ignore both silently: a misspelt
    ``-p max_command_lead:=0.05`` would leave the safety bound at its default unnoticed. A
    file is only warned about, since a shared file may hold other nodes' parameters.
    """
    import difflib
    from dob_control.common.parameter_table import RCLPY_OWN
    known = set(known) | RCLPY_OWN

    def hint(name):
        close = difflib.get_close_matches(name, sorted(known), n=1)
        return f' (did you mean {close[0]}?)' if close else ''
    for name in command_line_parameters(argv, prog):
        if name not in known:
            return (f'-p {name}: {prog} has no parameter {name!r}{hint(name)}; '
                    f'`{prog} --help` lists them'), []
    warnings = [f'warning: parameter file sets {name!r}, which {prog} does not have{hint(name)}: '
                'ignored' for name in dict.fromkeys(file_parameters(argv, prog))
                if name not in known]
    return None, warnings


_RCLPY_TYPE = {'int': 'integer', 'int_array': 'integer_array'}
"""Our type names where rclpy's (``Parameter.Type``, lower case) differ."""


def _rclpy_type(kind: str) -> str:
    return _RCLPY_TYPE.get(kind, kind)


def _own_parameters() -> dict:
    """Return the parameters rclpy declares on every node (`RCLPY_OWN`) as rows: booleans."""
    from dob_control.common.parameter_table import Parameter, RCLPY_OWN
    return {name: Parameter(name, 'bool', False, '') for name in RCLPY_OWN}


def _form(p) -> str:
    """How a value of ``p`` is written on the command line, for a refusal ('' for none)."""
    if p.type == 'bool_array':
        n = p.fixed_size or 3
        example = ','.join(['true'] + ['false'] * (n - 1))
        return f'{p.range_text() or "booleans"}, e.g. -p {p.name}:=[{example}]'
    return p.allowed_text()


def value_problem(p, text: str, kind: str, value) -> str | None:
    """
    One line refusing the value rcl parsed from ``-p NAME:=text`` for row ``p``, or None.

    ``kind``, ``value``: what `rcl_yaml.parse_value` returned. The checks rclpy makes of a
    start-up value (its type, then the descriptor's range), worded as
    `parameter_exception_message` words rclpy's refusals, then the row's own `Parameter.check`
    (choices, sizes, strict bounds), prefixed ``invalid start-up parameters:``. A row of
    ``dynamic_typing`` takes any type (its node converts the value, e.g. ``poses:=[1,4]``):
    its check is the node's.
    """
    from dob_control.common.parameter_table import ParameterError
    name = p.name
    if p.dynamic_typing:
        return None
    if kind != p.type:
        line = f'parameter {name}: {text} is {_rclpy_type(kind)}, {name} is {_rclpy_type(p.type)}'
        if kind == 'int' and p.type == 'double':
            return line + f' (write {float(value)!r})'
        if kind == 'int_array' and p.type == 'double_array':
            return line + f" (write [{', '.join(repr(float(v)) for v in value)}])"
        form = _form(p)
        return line + (f' ({form})' if form else '')
    if p.bounds is not None and kind in ('int', 'double'):
        low, high = (float(b) for b in p.bounds) if kind == 'double' else p.bounds
        if not low <= value <= high:
            return f'parameter {name}: {text} is outside the allowed range {low} .. {high}'
    try:
        p.check(value)
    except ParameterError as err:
        return f'invalid start-up parameters: {err}'
    return None


def parameter_rule_problem(argv, prog: str, table) -> str | None:
    """
    One line refusing the first ``-p`` of ``argv`` for ``prog`` whose value is wrong, or None.

    Each rule is checked alone, its value as rcl parses it (`rcl_yaml.parse_value`), against
    the row of `table` (a `dob_control.common.parameter_table.ParameterTable`) or rclpy's own
    booleans: as rclpy checks it when no parameter file comes with it. rcl would keep a ``-p`` of
    another type than a file's value beside it and rclpy would read the file's (module
    `rcl_yaml`), and a ``-p`` before a file that sets the same parameter is replaced by the
    file's value: neither reaches the node, and both are still refused here when wrong.
    Unknown names are `unknown_parameter_problem`'s.
    """
    from dob_control.ros.rcl_yaml import parse_value
    rows = {**_own_parameters(), **{p.name: p for p in table}}
    for node, name, text, _ in parameter_rules(argv):
        if not rule_applies(node, prog) or name not in rows:
            continue
        parsed = parse_value(text)
        if parsed is None:                 # rcl refused it (reported before) or no parser
            continue
        why = value_problem(rows[name], text, *parsed)
        if why:
            return why
    return None


def replaced_rule_warnings(argv, prog: str) -> list[str]:
    """
    Warning lines for each ``-p`` that a later ``--params-file`` replaces (rcl: the last wins).

    A ``-p`` of the same type as the file's value is replaced by it (a value of another type
    is refused by `parameter_rule_problem`); the user may have meant the ``-p`` to win.
    """
    ros, out = ros_section(argv), []
    files = [(i + 1, ros[i + 1]) for i, a in enumerate(ros[:-1]) if a == '--params-file']
    for node, name, text, at in parameter_rules(argv):
        if not rule_applies(node, prog):
            continue
        later = [path for i, path in files if i > at and name in _names_in_file(path, prog)]
        if later:
            out.append(f'warning: -p {name}:={text} comes before --params-file {later[-1]}, '
                       f"which sets {name} too: rcl applies the last, the file's value")
    return out


def check_command_line(argv, prog: str, description: str = '', parameters=()):
    """
    Check a node's command line as `entry.run_node` does before rclpy starts; print nothing.

    Parameters
    ----------
    argv : list of str
        The whole command line, the executable first.
    prog, description : str
        The executable's name and its ``--help`` text.
    parameters : ParameterTable or sequence of rows
        As for `entry.run_node`: with the table every ``-p`` is checked.

    Returns
    -------
    problem : str or None
        The one line refusing the command line (without ``PROG: error:``; `entry.run_node`
        prints it and exits 2), or None.
    warnings : list of str
        Warning lines (without ``PROG:``).
    options : argparse.Namespace or None
        The parsed options (``check_args``); None when refused.

    Raises
    ------
    SystemExit
        For ``--help`` (0) and an argparse refusal (2, after one line on stderr), as argparse.

    """
    from rclpy.utilities import remove_ros_args

    from dob_control.common.parameter_table import ParameterTable
    from dob_control.ros.rcl_errors import ros_args_message
    table = parameters if isinstance(parameters, ParameterTable) else None
    if table is not None:
        parameters = table.help_rows()
    problem = params_file_problem(argv)
    if problem:
        return problem, [], None
    try:
        rest = remove_ros_args(argv)
    except Exception as err:  # noqa: BLE001 - RCLInvalidROSArgsError, UnknownROSArgsError
        return ros_args_message(err, table), [], None
    options = _parser(prog, description, parameters).parse_args(rest[1:])
    warnings = []
    if parameters:
        problem, warnings = unknown_parameter_problem(argv, prog, (p[0] for p in parameters))
        if problem is None and table is not None:
            problem = parameter_rule_problem(argv, prog, table)
            warnings += replaced_rule_warnings(argv, prog)
        if problem:
            return problem, [], None
    return None, warnings, options


def _parser(prog: str, description: str, rows):
    """Return the executable's argument parser: ``--help`` with `rows`, ``--check-args``."""
    import argparse

    from dob_control.common.arg_parser import OneLineParser
    parser = OneLineParser(
        prog=prog, description=description, epilog=parameter_epilog(rows),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--check-args', action='store_true',
                        help='check the command line and every -p value as at start, then '
                             'exit: 0, or 2 with the one line; nothing starts (the rules '
                             'between parameters are checked by the node at start)')
    return parser
