"""
The shared `run_node` of every node executable: the checked command line, rclpy, shutdown.

The command line is checked before anything starts (`command_line`); SIGINT and SIGTERM are
recorded, never raised (`signals`); the exit status is that of `exit_status`.
"""
from __future__ import annotations

import signal
import sys

from dob_control.ros import signals
from dob_control.ros.command_line import check_command_line
from dob_control.ros.exit_status import EXIT_DONE, EXIT_USAGE
from dob_control.ros.rcl_errors import parameter_exception_message, ros_args_message
from dob_control.ros.signals import Interrupted, check_stop, exit_code_for, stop_requested


def run_node(node_factory, prog: str, description: str, parameters=(), argv=None) -> int:
    """
    Check the command line, start rclpy, spin the node ``node_factory()`` makes, shut down.

    Parameters
    ----------
    node_factory : callable
        Makes the node (an ``rclpy.node.Node``). May raise ``SystemExit(code)`` (a string
        code is printed as ``PROG: error: CODE``, status 2), ``ParameterException`` (2) or
        `signals.Interrupted` (from `signals.check_stop`); the node's callbacks may raise
        ``SystemExit`` to end the run with that status. A node with a ``done`` future
        (``rclpy.task.Future``) ends its run by completing it; its result is the status,
        read as a ``SystemExit`` code.
    prog, description : str
        The executable's name and its ``--help`` text.
    parameters : ParameterTable or sequence of rows
        The node's `dob_control.common.parameter_table.ParameterTable` (or only its --help
        rows, `command_line.parameter_epilog`): with the table every ``-p`` is checked before
        rclpy starts (`command_line.parameter_rule_problem`), with or without a parameter
        file.
    argv : list of str, optional
        The command line; ``sys.argv`` by default.

    Returns
    -------
    int
        The exit status (`exit_status`).

    """
    try:
        signals.install_signal_handlers()
        argv = list(sys.argv if argv is None else argv)
        code, table = _check_command_line(prog, description, parameters, argv)
        if code is not None:
            return code
        if stop_requested() is not None:
            return exit_code_for(stop_requested())
        return _run(node_factory, prog, argv, table)
    finally:
        signals.ignore_signals_while_exiting()     # on every way out, also the early returns


def _exit_status(prog: str, code) -> int:
    """Return the status of a ``SystemExit`` code: a string is a refusal, printed (2)."""
    if isinstance(code, str):
        print(f'{prog}: error: {code}', file=sys.stderr)
        return EXIT_USAGE
    return int(code or 0)


def _check_command_line(prog, description, parameters, argv):
    """``(status, table)``: a status to exit with now (a refusal, --check-args) or None."""
    from dob_control.common.parameter_table import ParameterTable
    table = parameters if isinstance(parameters, ParameterTable) else None
    problem, warnings, options = check_command_line(argv, prog, description, parameters)
    if problem:
        print(f'{prog}: error: {problem}', file=sys.stderr)
        return EXIT_USAGE, table
    for line in warnings:
        print(f'{prog}: {line}', file=sys.stderr)
    return (EXIT_DONE if options.check_args else None), table


def _run(node_factory, prog, argv, table) -> int:
    """Start rclpy, make and spin the node until its run ends or a stop; the exit status."""
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as err:  # noqa: BLE001 - what remove_ros_args let through
        print(f'{prog}: error: {ros_args_message(err, table)}', file=sys.stderr)
        return EXIT_USAGE
    node = executor = code = None       # code None: the run did not end by itself
    try:
        check_stop()
        node = node_factory()
        executor = rclpy.get_global_executor()
        signals.watch_executor(executor)
        executor.add_node(node)
        code = _spin(executor, node, prog)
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
        if executor is not None:
            signals.unwatch_executor(executor)
        _close(node, rclpy)
    if code is None:                    # stopped by a signal before the run ended
        return exit_code_for(stop_requested() or signal.SIGINT)
    return code


def _spin(executor, node, prog):
    """Spin until a stop, the node's ``done`` or a shutdown; the status, None on a stop."""
    timeout = None if signals.has_wakeup() else signals.POLL_S
    run_done = getattr(node, 'done', None)
    while stop_requested() is None and node.context.ok() and not (
            run_done is not None and run_done.done()):
        executor.spin_once(timeout_sec=timeout)
    if run_done is not None and run_done.done():
        return _exit_status(prog, run_done.result())    # the run ended
    if stop_requested() is None:
        return EXIT_DONE                # the context was shut down from outside
    return None


def _close(node, rclpy) -> None:
    """Close (its ``close()``) and destroy the node, shut rclpy down, ignore late signals."""
    try:
        if node is not None:
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
        signals.ignore_signals_while_exiting()
