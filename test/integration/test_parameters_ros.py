"""
Parameters as ROS users keep them, over DDS: dump and reload, load; use_sim_time.

`ros2 param dump` lists a node's parameters and writes them with PyYAML
(``yaml.dump({node: {'ros__parameters': values}}, default_flow_style=False)``); a restart
with ``--params-file`` of that file goes through rcl's YAML parser; `ros2 param load` sets
every parameter of the file through the node's parameter services. The ros2 tools are not
installed here: these tests do what they do with the same services and the same libraries.
That every shipped file goes through rcl's parser is test/unit/test_parameters.py's.
"""
from pathlib import Path

import pytest
import yaml

from ros_harness import NodeProcess

from dob_control.common.parameter_table import RCLPY_OWN

CONFIG = Path(__file__).resolve().parents[2] / 'config'

NODES = {
    'dob_controller': dict(ros_args=['--params-file', str(CONFIG / 'dob_proposed.yaml')]),
    'robot_emulator': dict(params=dict(lockstep=True, preset='linear')),
    # waits for a robot that never comes (its parameters are served meanwhile)
    'identification': dict(ros_args=['--params-file', str(CONFIG / 'identification.yaml'),
                                     '-p', "emulator_node:=''", '-p', 'wait_timeout_s:=600.0',
                                     '-p', 'output_dir:=/tmp']),
}


class Params:
    """What `ros2 param dump` / `load` do, through a probe's parameter client."""

    def __init__(self, probe, node_name):
        from rclpy.parameter_client import AsyncParameterClient
        self.probe = probe
        self.node_name = node_name
        self.client = AsyncParameterClient(probe.node, node_name)
        probe.spin_until(lambda: self.client.wait_for_services(0.01), 120,
                         f'parameter services of {node_name}')

    def _call(self, make, what):
        """
        Call the service ``make()`` asks, again if unanswered for 20 s (up to 4 times).

        Right after a restart the graph can still list the stopped node's services; a
        request that reached them is never answered, a new one reaches the new node.
        """
        for attempt in range(4):
            fut = make()
            try:
                self.probe.spin_until(fut.done, 20, what)
                return fut.result()
            except TimeoutError:
                if attempt == 3:
                    raise

    def dump(self) -> dict:
        from rclpy.parameter import parameter_value_to_python
        names = sorted(self._call(self.client.list_parameters, 'list').result.names)
        values = self._call(lambda: self.client.get_parameters(names), 'get').values
        out = {}
        for n, v in zip(names, values):
            value = parameter_value_to_python(v)
            out[n] = list(value) if isinstance(value, (list, tuple)) or \
                hasattr(value, 'tolist') or type(value).__name__ == 'array' else value
        return out

    def read_only(self, names) -> set:
        desc = self._call(lambda: self.client.describe_parameters(names), 'describe').descriptors
        return {d.name for d in desc if d.read_only}

    def load(self, values: dict):
        from rclpy.parameter import Parameter
        params = [Parameter(k, value=v) for k, v in values.items()]
        return self._call(lambda: self.client.set_parameters(params), 'set').results


def _help_read_only(exe) -> set:
    """
    Return the parameters that ``exe --help`` marks read-only.

    The parameter list of ``--help`` is `command_line.parameter_epilog` of the node's table, as
    `command_line.check_command_line` builds it (read in-process; that the executables print their
    --help is test_package.py's).
    """
    from dob_control.controller import params as controller_params
    from dob_control.experiments import identification_params
    from dob_control.ros import command_line
    from robot_emulator import parameters as emulator_params
    table = {'dob_controller': controller_params.TABLE,
             'identification': identification_params.TABLE,
             'robot_emulator': emulator_params.TABLE}[exe]
    out = command_line.parameter_epilog(table.help_rows())
    rows = out[out.index('parameters ('):].splitlines()[1:]
    return {line.split()[0] for line in rows
            if line.startswith('  ') and line.rstrip().endswith('read-only)')}


def _node_names(probe):
    return {(ns.rstrip('/') + '/' + n) for n, ns in probe.node.get_node_names_and_namespaces()}


def _write_dump(tmp_path, node_name, values):
    text = yaml.dump({node_name: {'ros__parameters': values}}, default_flow_style=False)
    path = tmp_path / f"{node_name.strip('/').replace('/', '__')}.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize('exe', sorted(NODES))
def test_dump_restart_and_load_round_trip(exe, probe, node_log_dir, tmp_path):
    first = NodeProcess(exe, log_dir=node_log_dir, **NODES[exe])
    p = Params(probe, f'/{exe}')
    dumped = p.dump()
    path = _write_dump(tmp_path, f'/{exe}', dumped)
    # rcl reads back exactly what PyYAML wrote (no bare y, no mixed arrays)
    first.stop()
    assert first.proc.returncode == 130, first.log()[-2000:]   # stopped by SIGINT
    # the process has exited; its participant leaves the graph with its last announcement, or
    # (that announcement lost on a loaded machine) when its DDS lease expires: up to minutes
    probe.spin_until(lambda: f'/{exe}' not in _node_names(probe), 180, f'/{exe} to leave')
    second = NodeProcess(exe, log_dir=node_log_dir, ros_args=['--params-file', str(path)])
    p2 = Params(probe, f'/{exe}')
    assert second.alive(), second.log()[-2000:]
    again = p2.dump()
    assert again == dumped
    # --help marks read-only exactly what the node's descriptors declare read-only
    read_only = p2.read_only(list(dumped))
    assert _help_read_only(exe) == read_only - RCLPY_OWN
    # `ros2 param load` of the dump: every parameter that is not read-only is accepted
    writable = {k: v for k, v in dumped.items() if k not in read_only}
    results = p2.load(writable)
    refused = {k: r.reason for k, r in zip(writable, results) if not r.successful}
    assert not refused
    assert second.alive()


@pytest.mark.parametrize('exe', ['dob_controller', 'identification'])
def test_use_sim_time_on_the_controller_and_experiment_is_accepted(exe, probe, node_log_dir):
    """
    Both go by message stamps, not by their clock.

    Sim time changes only the stamps of their own /diagnostics and logs.
    """
    NodeProcess(exe, log_dir=node_log_dir, **NODES[exe])
    p = Params(probe, f'/{exe}')
    for value in (True, False):
        (r,) = p.load({'use_sim_time': value})
        assert r.successful, r.reason
    assert p.dump()['use_sim_time'] is False


def test_use_sim_time_on_the_emulator_is_refused_with_a_reason(probe, node_log_dir):
    NodeProcess('robot_emulator', log_dir=node_log_dir, params=dict(lockstep=True))
    p = Params(probe, '/robot_emulator')
    (r,) = p.load({'use_sim_time': True})        # refused at start too: test_refusals.py
    assert not r.successful and 'use_sim_time' in r.reason and 'clock' in r.reason, r.reason
    (r,) = p.load({'use_sim_time': False})
    assert r.successful, r.reason
    # a refusal names the offending element and prints values as a user writes them
    (r,) = p.load({'friction_coulomb_nm': [1.0, 2.0, 3.0, -4.0, 5.0, 6.0]})
    assert not r.successful and 'element 3 = -4' in r.reason and 'array(' not in r.reason
