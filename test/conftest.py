"""
Session set-up shared by all tests.

ROS traffic of a test session stays private: its own ROS_DOMAIN_ID and discovery limited to
localhost, set before any rclpy context is created here or in a started node. The domain is
one no other test session on this machine holds: each session takes an exclusive lock on
``/tmp/dob_control-domain-N.lock`` for its whole life (released by the kernel when it ends,
also on a crash), so two suites side by side never share a domain.

Every test that starts a ROS node (an installed executable that creates one, or a script that
starts them) or a DDS participant of its own is marked ``ros``: ``pytest -m "not ros"`` runs
the ROS-free rest (the control mathematics, the analysis, the recordings, the cores of the
nodes) in a minute or two.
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


ROS_FIXTURES = {'probe', 'node_log_dir'}
"""Fixtures of tests that start nodes or a participant (the graph probe, the nodes' logs)."""
ROS_MODULES = {'test_bad_input', 'test_scripts', 'test_signals', 'test_step_experiments',
               'test_identification_node', 'test_controller_node', 'test_emulator_ros',
               'test_two_hosts', 'test_namespaces'}
"""Modules whose every test starts executables that create a node (or scripts that start
them) without those fixtures."""


def pytest_configure(config):
    config.addinivalue_line('markers', 'ros: starts ROS nodes or a DDS participant '
                                       '(pytest -m "not ros" runs the rest)')


def pytest_collection_modifyitems(config, items):
    for item in items:
        module = item.module.__name__.rsplit('.', 1)[-1] if item.module else ''
        if ROS_FIXTURES & set(getattr(item, 'fixturenames', ())) or module in ROS_MODULES:
            item.add_marker(pytest.mark.ros)


@pytest.fixture(autouse=True)
def _unmarked_tests_start_no_node(request, monkeypatch):
    """
    Fail a test without the ``ros`` marker that starts a node or a probe, naming the marker.

    So ``pytest -m "not ros"`` stays free of ROS traffic as tests are added.
    """
    if request.node.get_closest_marker('ros') is not None:
        return
    import ros_harness

    def refuse(*_args, **_kwargs):
        pytest.fail(f'{request.node.nodeid} starts a ROS node or participant: mark it '
                    '@pytest.mark.ros (see test/conftest.py)', pytrace=False)
    monkeypatch.setattr(ros_harness.NodeProcess, '__init__', refuse)
    monkeypatch.setattr(ros_harness.GraphProbe, '__init__', refuse)
