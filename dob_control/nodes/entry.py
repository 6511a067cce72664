"""
The shared `main()` of every node executable: --help, rclpy start-up and clean shutdown.

`ros2 run dob_control <exe> --help` prints what the node does, its parameters and its exit
codes without starting ROS; everything after ``--ros-args`` goes to rclpy as usual. A bad
command line (an unknown ROS argument, a ``-p`` value rcl cannot parse, a ``--params-file``
that is missing or not a ROS 2 parameter file, a ``-p`` of an unknown name or with a value its
parameter refuses) is one line on stderr and exit status 2, before anything starts. Every
``-p`` is checked alone, its value as rcl's own parser reads it, whether or not a parameter
file comes with it: rcl would keep a ``-p`` of another type than the file's value beside it
and rclpy would start the node on the file's (`dob_control.nodes.rcl_yaml`).

Exit status (every node executable)
    0    done (or stopped by an external ``rclpy`` shutdown)
    1    failure (the node reports why in its log)
    2    bad arguments or parameters, or a refused request; nothing was done
    130  interrupted by SIGINT (Ctrl-C), 128 + 2
    143  stopped by SIGTERM, 128 + 15

Signals. rclpy's own SIGINT/SIGTERM handlers are not installed
(``SignalHandlerOptions.NO``): they raise ``KeyboardInterrupt`` in the main thread wherever
it is, which inside an rclpy C call (``take_message``, node creation) surfaces as a
``RuntimeError`` or ``RCLError`` with exit status 1, or shut the context down under a node
that is being built. Instead this module installs, as soon as a node executable imports it
(only there: a test session that imports it keeps its Ctrl-C), a Python handler that only
*records* the signal, and wakes the executor through a wake-up pipe
(``signal.set_wakeup_fd``) read by a small thread. Nothing is ever raised asynchronously:
the spin loop of `run_node` and the waits of a node (`sleep`, `wait_until`,
`spin_until_done`, `check_stop`) see the request at a point of their choosing, the node's
``close()`` runs (recorders finalise their files there), the node is destroyed, rclpy is
shut down and the process exits with 130 (SIGINT) or 143 (SIGTERM). Further signals while
stopping and exiting are ignored (the shutdown is bounded; SIGKILL still works and a
recording keeps every completed chunk). Once the handlers are installed, SIGINT and SIGTERM
are unblocked: the node executables of an ament prefix laid out by
scripts/install_ament_prefix.sh (the venv) start Python with both blocked (``env
--block-signal``), so that a Ctrl-C during Python's start-up (its ``site`` import, where the
venv's rclpy wheels re-execute the interpreter) or the executable module's imports stays
pending until here and then ends the node like any other: quietly, exit status 130 (143).
Started otherwise (a colcon build's console script), a signal that arrives before this module
is imported ends the process the default way: by the signal (a shell's 130), with Python's
``KeyboardInterrupt`` traceback if it came during an import.
"""
from __future__ import annotations

import argparse
import ast
import os
import re
import signal
import sys
import threading
import time

from dob_control.cli.parser import OneLineParser

# One BLAS thread per node, set before numpy is imported (this module comes first in every
# node): the nodes multiply matrices of a few rows per step, and OpenBLAS's worker thread,
# spinning after each call, took 70-80 % of a core in the emulator; with one thread lockstep
# ran at 3.4x real time instead of 2.3x. A value the user set is kept.
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

EXIT_DONE = 0
EXIT_FAILURE = 1
EXIT_USAGE = 2
EXIT_SIGNAL_BASE = 128
HANDLED_SIGNALS = (signal.SIGINT, signal.SIGTERM)

EXIT_CODES_HELP = ('exit status: 0 done; 1 failure; 2 bad arguments or parameters (nothing '
                   'was done); 130 interrupted by SIGINT (Ctrl-C); 143 stopped by SIGTERM. '
                   'On Ctrl-C or SIGTERM the node stops cleanly: open recordings are '
                   'finalised.')

POLL_S = 0.1
"""Longest a wait of this module sleeps before looking at a stop request again, s."""


class Interrupted(BaseException):
    """
    Raised by `check_stop` (never by a signal handler) when SIGINT/SIGTERM was received.

    A `BaseException`, like `KeyboardInterrupt`, so that ``except Exception`` in a node does
    not swallow it; `run_node` turns it into exit status 128 + signal number.
    """

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


# ---------------------------------------------------------------------------------------------
# signal handling (the process-wide state; everything else reads it)
# ---------------------------------------------------------------------------------------------

class _StopState:

    def __init__(self):
        self.signum: int | None = None
        self.executors: list = []        # woken when a signal arrives
        self.installed = False
        self.wakeup = False              # the wake-up pipe and its thread are running


_STATE = _StopState()


def stop_requested() -> int | None:
    """Return the number of the first SIGINT/SIGTERM received, or None."""
    return _STATE.signum


def exit_code_for(signum: int) -> int:
    """Exit status of a process stopped by ``signum``: 128 + signum (130, 143)."""
    return EXIT_SIGNAL_BASE + int(signum)


def check_stop() -> None:
    """Raise `Interrupted` if a stop was requested (call it at safe points of long work)."""
    if _STATE.signum is not None:
        raise Interrupted(_STATE.signum)


def _request(signum: int) -> None:
    if _STATE.signum is None:
        _STATE.signum = int(signum)
    for ex in list(_STATE.executors):
        try:
            ex.wake()
        except Exception:  # noqa: BLE001 - an executor already shut down
            pass


def _on_signal(signum, _frame) -> None:
    """
    Python-level handler (main thread, between bytecodes): never raises.

    With the wake-up pipe it leaves the recording to the pipe's reader, which sees the signals in
    the order they arrived (Python runs pending handlers in signal-number order, so SIGTERM then
    SIGINT would otherwise read as SIGINT).
    """
    if not _STATE.wakeup:
        _request(signum)


def _wakeup_reader(fd: int) -> None:
    """
    Thread: wake the executors when a signal arrives, so the spin loop sees the request.

    The C-level handler writes each signal's number into the pipe even while the main thread waits
    inside rcl.
    """
    while True:
        try:
            data = os.read(fd, 64)
        except InterruptedError:
            continue
        except OSError:
            return
        if not data:
            return
        for signum in data:
            if signum in HANDLED_SIGNALS:
                _request(signum)


def install_signal_handlers() -> None:
    """
    Install the recording SIGINT/SIGTERM handlers and the wake-up pipe, then unblock both.

    Idempotent; only from the main thread (elsewhere it does nothing). A signal held blocked
    since start-up (module docstring) is handled then.
    """
    if _STATE.installed or threading.current_thread() is not threading.main_thread():
        return
    for sig in HANDLED_SIGNALS:
        signal.signal(sig, _on_signal)
    _STATE.installed = True
    try:
        try:
            r, w = os.pipe()
            os.set_blocking(w, False)
            signal.set_wakeup_fd(w, warn_on_full_buffer=False)
        except (OSError, ValueError):
            return                       # no wake-up: the spin loop polls instead
        threading.Thread(target=_wakeup_reader, args=(r,), name='signal-wakeup',
                         daemon=True).start()
        _STATE.wakeup = True
    finally:
        # blocked by the launcher during start-up (module docstring): what came since is
        # delivered now, to the handlers above
        signal.pthread_sigmask(signal.SIG_UNBLOCK, HANDLED_SIGNALS)


def _ignore_signals_while_exiting() -> None:
    """
    Ignore further SIGINT/SIGTERM until the process has exited: the node is closed.

    (Python's finalisation would put SIG_DFL back under a Python handler, and a second Ctrl-C then
    would end the process by the signal instead of its exit status.)
    """
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in HANDLED_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
    _STATE.installed = False


def sleep(seconds: float) -> None:
    """`time.sleep` that returns early (raising `Interrupted`) on a stop request."""
    deadline = time.monotonic() + seconds
    while True:
        check_stop()
        left = deadline - time.monotonic()
        if left <= 0:
            return
        time.sleep(min(left, POLL_S))


def wait_until(predicate, timeout: float, poll: float = 0.05) -> bool:
    """
    Poll ``predicate()`` until true (True) or ``timeout`` s pass (False).

    `Interrupted` on a stop request.
    """
    deadline = time.monotonic() + timeout
    while True:
        check_stop()
        if predicate():
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(min(poll, max(deadline - time.monotonic(), 0.0)))


def spin_until_done(node, future, timeout: float) -> bool:
    """
    Spin ``node`` on rclpy's global executor until ``future`` is done or ``timeout`` s pass.

    True when done, False on the timeout; `Interrupted` on a stop request.
    """
    import rclpy
    executor = rclpy.get_global_executor()
    executor.add_node(node)
    deadline = time.monotonic() + timeout
    while not future.done():
        check_stop()
        left = deadline - time.monotonic()
        if left <= 0 or not node.context.ok():
            return False
        executor.spin_once(timeout_sec=min(left, POLL_S))
    return True


NODE_EXECUTABLES = ('robot_emulator', 'dob_controller', 'identification')


def _is_node_executable(argv0: str) -> bool:
    """Whether this process is one of the node executables (their console scripts)."""
    return os.path.basename(argv0) in NODE_EXECUTABLES


# as early as the executable imports this module; a process that only imports it (a test
# session, a notebook) keeps its own Ctrl-C: run_node installs the handlers itself
if _is_node_executable(sys.argv[0] if sys.argv else ''):
    install_signal_handlers()


# ---------------------------------------------------------------------------------------------
# the command line
# ---------------------------------------------------------------------------------------------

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
    from dob_control.parameters import RCLPY_OWN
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
    from dob_control.parameters import Parameter, RCLPY_OWN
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
    from dob_control.parameters import ParameterError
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
    the row of `table` (a `dob_control.parameters.ParameterTable`) or rclpy's own booleans:
    as rclpy checks it when no parameter file comes with it. rcl would keep a ``-p`` of
    another type than a file's value beside it and rclpy would read the file's (module
    `rcl_yaml`), and a ``-p`` before a file that sets the same parameter is replaced by the
    file's value: neither reaches the node, and both are still refused here when wrong.
    Unknown names are `unknown_parameter_problem`'s.
    """
    from dob_control.nodes.rcl_yaml import parse_value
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

    With the node's `table` (a `dob_control.parameters.ParameterTable`), a ``-p`` that mixes
    booleans and strings is answered with the form the parameter takes: booleans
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


# ---------------------------------------------------------------------------------------------
# run
# ---------------------------------------------------------------------------------------------

def run_node(node_factory, prog: str, description: str, parameters=(), argv=None) -> int:
    """
    Parse --help, start rclpy, spin the node made by ``node_factory()``, shut down cleanly.

    ``parameters`` is the node's `dob_control.parameters.ParameterTable` (or only its
    --help rows, `parameter_epilog`): with the table every ``-p`` is checked before rclpy
    starts (`parameter_rule_problem`), whether or not a parameter file comes with it.
    Returns the exit status of the module docstring. ``node_factory`` may raise
    ``SystemExit(code)`` (a string code: printed as ``PROG: error: CODE``, status 2),
    `ParameterException` (2) or `Interrupted` (from `check_stop`); the node's own callbacks
    may raise ``SystemExit`` to end the run with that status. A node with a ``done`` future
    (``rclpy.task.Future``) ends its run by completing it: spinning stops and its result is
    the status, read as a ``SystemExit`` code.
    """
    try:
        return _run_node(node_factory, prog, description, parameters, argv)
    finally:
        _ignore_signals_while_exiting()     # on every way out, also the early returns


def _exit_status(prog: str, code) -> int:
    """Return the status of a ``SystemExit`` code: a string is a refusal, printed (2)."""
    if isinstance(code, str):
        print(f'{prog}: error: {code}', file=sys.stderr)
        return EXIT_USAGE
    return int(code or 0)


def check_command_line(argv, prog: str, description: str = '', parameters=()):
    """
    Check a node's command line as `run_node` does before rclpy starts; print nothing.

    ``parameters``: as for `run_node`. Returns ``(problem, warnings, options)``: the one line
    refusing it (without ``PROG: error:``; `run_node` prints it and exits 2) or None, the
    warning lines (without ``PROG:``), and the parsed options (None when refused). ``--help``
    and an argparse refusal raise ``SystemExit`` as argparse does (0; 2 after one line on
    stderr). The checks between parameters are the node's, at start.
    """
    from rclpy.utilities import remove_ros_args

    from dob_control.parameters import ParameterTable
    table = parameters if isinstance(parameters, ParameterTable) else None
    if table is not None:
        parameters = table.help_rows()
    parser = OneLineParser(
        prog=prog, description=description, epilog=parameter_epilog(parameters),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    problem = params_file_problem(argv)
    if problem:
        return problem, [], None
    try:
        rest = remove_ros_args(argv)
    except Exception as err:  # noqa: BLE001 - RCLInvalidROSArgsError, UnknownROSArgsError
        return ros_args_message(err, table), [], None
    parser.add_argument('--check-args', action='store_true',
                        help='check the command line and every -p value as at start, then '
                             'exit: 0, or 2 with the one line; nothing starts (the rules '
                             'between parameters are checked by the node at start)')
    options = parser.parse_args(rest[1:])
    warnings = []
    if parameters:
        problem, warnings = unknown_parameter_problem(argv, prog, (p[0] for p in parameters))
        if problem is None and table is not None:
            problem = parameter_rule_problem(argv, prog, table)
            warnings += replaced_rule_warnings(argv, prog)
        if problem:
            return problem, [], None
    return None, warnings, options


def _run_node(node_factory, prog, description, parameters, argv) -> int:
    install_signal_handlers()
    argv = list(sys.argv if argv is None else argv)
    from dob_control.parameters import ParameterTable
    table = parameters if isinstance(parameters, ParameterTable) else None
    problem, warnings, options = check_command_line(argv, prog, description, parameters)
    if problem:
        print(f'{prog}: error: {problem}', file=sys.stderr)
        return EXIT_USAGE
    for line in warnings:
        print(f'{prog}: {line}', file=sys.stderr)
    if options.check_args:
        return EXIT_DONE
    if stop_requested() is not None:
        return exit_code_for(stop_requested())

    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as err:  # noqa: BLE001 - what remove_ros_args let through
        print(f'{prog}: error: {ros_args_message(err, table)}', file=sys.stderr)
        return EXIT_USAGE
    node = None
    code = None                         # None: the run did not end by itself
    executor = None
    try:
        check_stop()
        node = node_factory()
        executor = rclpy.get_global_executor()
        _STATE.executors.append(executor)
        executor.add_node(node)
        timeout = None if _STATE.wakeup else POLL_S
        run_done = getattr(node, 'done', None)
        while stop_requested() is None and node.context.ok() and not (
                run_done is not None and run_done.done()):
            executor.spin_once(timeout_sec=timeout)
        if run_done is not None and run_done.done():
            code = _exit_status(prog, run_done.result())    # the run ended
        elif stop_requested() is None:
            code = EXIT_DONE            # the context was shut down from outside
    except Interrupted:
        pass
    except ExternalShutdownException:
        code = EXIT_DONE
    except ParameterException as err:   # a start-up value outside its declared range
        print(f'{prog}: error: {parameter_exception_message(err)}', file=sys.stderr)
        code = EXIT_USAGE
    except SystemExit as done:          # a node that finishes its job (or refuses) exits so
        code = _exit_status(prog, done.code)
    finally:
        if executor is not None and executor in _STATE.executors:
            _STATE.executors.remove(executor)
        try:
            if node is not None:
                close = getattr(node, 'close', None)
                if close is not None:
                    close()
                node.destroy_node()
        finally:
            rclpy.try_shutdown()
            _ignore_signals_while_exiting()
    if code is None:                    # stopped by a signal before the run ended
        return exit_code_for(stop_requested() or signal.SIGINT)
    return code
