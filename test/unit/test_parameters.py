"""
Every shipped parameter file goes through rcl's own parser, keyed ``/**`` (any namespace).

Dump, restart and load over DDS: test/integration/test_parameters_ros.py.
"""
from pathlib import Path

import pytest
import yaml

CONFIG = Path(__file__).resolve().parents[2] / 'config'
PARAM_FILES = sorted(p for p in CONFIG.glob('*.yaml') if p.name != 'poses.yaml')


@pytest.mark.parametrize('path', PARAM_FILES, ids=lambda p: p.name)
def test_every_config_file_loads_through_rcl(path):
    import rclpy
    from rclpy.context import Context
    ctx = Context()
    rclpy.init(args=['check', '--ros-args', '--params-file', str(path)], context=ctx)
    rclpy.shutdown(context=ctx)
    data = yaml.safe_load(path.read_text())
    assert list(data) == ['/**'], f'{path.name}: keyed {list(data)}, not /** (any namespace)'
