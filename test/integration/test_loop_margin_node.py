"""
A live ``ros2 param set`` of a setting whose DOB loop would ring is refused, changes nothing.

The refusal's wording and the margin: test/unit/test_loop_margin.py (also at start-up).
"""
from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_a_live_change_is_refused_with_its_margin_and_changes_nothing(probe, node_log_dir):
    from rclpy.parameter import Parameter, parameter_value_to_python
    from rclpy.parameter_client import AsyncParameterClient

    from ros_harness import NodeProcess
    ctl = NodeProcess('dob_controller', log_dir=node_log_dir,
                      ros_args=['--params-file', str(ROOT / 'config' / 'dob_proposed.yaml')])
    client = AsyncParameterClient(probe.node, 'dob_controller')
    probe.wait_for_node('/dob_controller')
    probe.spin_until(lambda: client.wait_for_services(0.01), 30, 'parameter services')

    def set_(**values):
        fut = client.set_parameters([Parameter(k, value=x) for k, x in values.items()])
        probe.spin_until(fut.done, 10, 'set_parameters')
        return fut.result().results[0]

    def get(name):
        fut = client.get_parameters([name])
        probe.spin_until(fut.done, 10, 'get_parameters')
        return parameter_value_to_python(fut.result().values[0])

    r = set_(q_cutoff_hz=249.9)
    assert not r.successful
    assert r.reason.startswith('refused: ') and r.reason.endswith('; nothing changed')
    assert 'q_cutoff_hz = 249.9 Hz' in r.reason and 'gain margin -' in r.reason, r.reason
    assert get('q_cutoff_hz') == 7.5
    r = set_(tau_n=0.0265)                          # a good change still goes through
    assert r.successful, r.reason
    # lowered, the margin lets an experiment past the boundary; raised again, refused
    assert set_(min_gain_margin_db=-40.0).successful
    assert set_(q_cutoff_hz=249.9).successful
    r = set_(min_gain_margin_db=6.0)
    assert not r.successful and 'min_gain_margin_db = 6 dB' in r.reason, r.reason
    assert get('min_gain_margin_db') == -40.0
    assert ctl.alive()
