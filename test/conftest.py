"""
Session set-up shared by all tests.

ROS traffic of a test session stays private: its own ROS_DOMAIN_ID and discovery limited to
localhost, set before any rclpy context is created here or in a started node. The domain is
one no other test session on this machine holds: each session takes an exclusive lock on
``/tmp/dob_control-domain-N.lock`` for its whole life (released by the kernel when it ends,
also on a crash), so two suites side by side never share a domain.
"""
import fcntl
import os
import random
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))


def _private_domain() -> int:
    """Lock the first free domain id in a random order of 1..200 for this process; return it."""
    ids = list(range(1, 201))
    random.SystemRandom().shuffle(ids)
    for n in ids:
        f = open(f'/tmp/dob_control-domain-{n}.lock', 'a')
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _private_domain.lock = f          # held until the process exits
        return n
    raise RuntimeError('no free ROS_DOMAIN_ID in 1..200 (every lock file is held)')


os.environ['ROS_DOMAIN_ID'] = str(_private_domain())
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
