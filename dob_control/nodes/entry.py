"""The shared `main()` of every node executable: --help, rclpy start-up and clean shutdown.

`ros2 run dob_control <exe> --help` prints what the node does and its parameters without
starting ROS; everything after ``--ros-args`` goes to rclpy as usual. Ctrl-C (SIGINT) and an
external shutdown end the node cleanly, running its ``close()`` if it has one (recorders
finalise their files there).
"""
from __future__ import annotations

import argparse
import sys

from dob_control.cli.parser import OneLineParser


def parameter_epilog(parameters) -> str:
    """Format ``(name, default, unit, description)`` rows for --help."""
    if not parameters:
        return ''
    width = max(len(p[0]) for p in parameters)
    lines = ['parameters (set at start with --ros-args -p NAME:=VALUE or --params-file FILE; '
             'those the node does not declare read-only also at run time with '
             'ros2 param set):']
    for name, default, unit, text in parameters:
        unit = f' [{unit}]' if unit else ''
        lines.append(f'  {name:<{width}}  {text}{unit} (default: {default})')
    return '\n'.join(lines)


def run_node(node_factory, prog: str, description: str, parameters=(), argv=None) -> int:
    """Parse --help, start rclpy, spin the node made by `node_factory()`, shut down cleanly."""
    argv = list(sys.argv if argv is None else argv)
    from rclpy.utilities import remove_ros_args
    parser = OneLineParser(
        prog=prog, description=description, epilog=parameter_epilog(parameters),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.parse_args(remove_ros_args(argv)[1:])

    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException
    rclpy.init(args=argv)
    node = None
    code = 0
    try:
        node = node_factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ParameterException as err:   # a start-up value outside its declared range
        print(f'{prog}: {err}', file=sys.stderr)
        code = 2
    except SystemExit as done:          # a node that finishes its job (or refuses) exits so
        if isinstance(done.code, str):
            print(f'{prog}: {done.code}', file=sys.stderr)
            code = 2
        else:
            code = int(done.code or 0)
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
