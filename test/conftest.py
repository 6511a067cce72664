"""Session set-up shared by all tests.

ROS traffic of a test session stays private: its own ROS_DOMAIN_ID and discovery limited to
localhost, set before any rclpy context is created here or in a started node.
"""
import os
import random
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

os.environ['ROS_DOMAIN_ID'] = str(random.SystemRandom().randint(1, 200))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)
os.environ.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '0')


@pytest.fixture
def node_log_dir(tmp_path):
    os.environ['DOB_TEST_LOG_DIR'] = str(tmp_path)
    return tmp_path


@pytest.fixture
def probe():
    from ros_harness import GraphProbe
    p = GraphProbe()
    yield p
    p.close()


@pytest.fixture(autouse=True)
def _stop_started_nodes():
    """Whatever a test started is stopped by PID after it, pass or fail."""
    yield
    from ros_harness import stop_all
    stop_all()
