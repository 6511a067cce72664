"""
The hot path's private rclpy API over real DDS: an rclpy upgrade that changes it fails here.

`dob_control.ros.hot_path` uses what rclpy's own executors use and documents nowhere:
``rclpy_implementation.WaitSet`` (its constructor, ``clear_entities``, ``add_subscription``,
``wait``, ``get_ready_entities``), ``Subscription.handle.take_message`` and its message info
(``source_timestamp``, ``received_timestamp``), ``Context.handle``. These tests run each over
real DDS, in one process on a private domain.
"""
import os
import threading
import time

import pytest
import rclpy
from geometry_msgs.msg import TwistStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy

from dob_control.common.robot_fault import ERROR, OK, WARN
from dob_control.ros import hot_path
from dob_control.ros.hot_path import Handoff, HotPath, apply_priority

QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture
def node():
    """Yield a node of this process (on the session's private domain, conftest)."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    n = rclpy.create_node('hot_path_test', context=ctx)
    yield n
    n.destroy_node()
    rclpy.shutdown(context=ctx)


def _wait_matched(pub, timeout_s=30.0):
    end = time.monotonic() + timeout_s
    while pub.get_subscription_count() < 1:
        assert time.monotonic() < end, 'the hot-path subscription never matched'
        time.sleep(0.01)


def test_the_hot_thread_takes_messages_with_their_timestamps(node):
    got, done = [], threading.Event()

    def handler(msg, info):
        got.append((msg.twist.linear.x, info, threading.current_thread().name))
        if len(got) == 5:
            done.set()

    hot = HotPath(node, 'test hot path')
    hot.subscription(TwistStamped, 'hot_path_topic', QOS, handler)
    pub = node.create_publisher(TwistStamped, 'hot_path_topic', QOS)
    hot.start()
    try:
        _wait_matched(pub)
        for k in range(5):
            m = TwistStamped()
            m.twist.linear.x = float(k)
            pub.publish(m)
        assert done.wait(30.0), f'the hot path took {len(got)} of 5 messages'
    finally:
        hot.stop()
    assert [x for x, _, _ in got] == [0.0, 1.0, 2.0, 3.0, 4.0]
    for _, info, thread in got:
        assert thread == 'test hot path'
        assert info['source_timestamp'] > 0 and info['received_timestamp'] > 0
        assert info['received_timestamp'] >= info['source_timestamp']
    assert hot.stopping


def test_the_executor_never_runs_a_hot_path_subscription(node):
    """The executor spins beside a hot path used without its thread: only `take` sees data."""
    hot = HotPath(node, 'unthreaded')
    hot.subscription(TwistStamped, 'hot_path_topic2', QOS, lambda m, i: None)
    pub = node.create_publisher(TwistStamped, 'hot_path_topic2', QOS)
    ex = SingleThreadedExecutor(context=node.context)
    ex.add_node(node)
    _wait_matched(pub)
    pub.publish(TwistStamped())
    ready, end = [], time.monotonic() + 30.0
    while not ready and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.01)      # would raise from hot_path._never_called
        ready = hot.wait(0.01)
    assert ready == [0]
    assert len(list(hot.take(0))) == 1 and list(hot.take(0)) == []
    ex.shutdown()


def test_handoff_runs_on_the_executor_thread_in_order(node):
    ran = []
    handoff = Handoff(node)
    ex = SingleThreadedExecutor(context=node.context)
    ex.add_node(node)
    t = threading.Thread(target=lambda: [handoff.post(ran.append, k) for k in range(3)])
    t.start()
    t.join()
    handoff.post(lambda: 1 / 0)             # a failing item is logged, the rest still runs
    # severities mixed (rclpy refuses one call site whose severity changes: one site each)
    for level in (OK, WARN, ERROR, OK):
        handoff.log(level, f'a line at level {level}')
    handoff.post(ran.append, 'after')
    failed = []
    handoff._logger = _Recorder(node.get_logger(), failed)
    end = time.monotonic() + 10.0
    while len(ran) < 4 and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    ex.shutdown()
    assert ran == [0, 1, 2, 'after']
    assert failed == ['ZeroDivisionError']        # only the failing item, not the log lines


class _Recorder:
    """The node's logger, noting what `Handoff` reports as failed."""

    def __init__(self, logger, failed):
        self._logger, self._failed = logger, failed

    def error(self, text):
        if 'hand-off' in text:
            self._failed.append(text.split(': ', 1)[1].split('(')[0])
        self._logger.error(text)

    def __getattr__(self, name):
        return getattr(self._logger, name)


@pytest.mark.skipif(os.geteuid() != 0, reason='SCHED_FIFO needs root here')
def test_priority_reaches_the_middleware_threads_not_the_executor(node):
    """With a node (Fast DDS's threads exist), `apply_priority` names and raises them."""
    tids = hot_path.middleware_threads()
    assert tids, 'no dds.* threads: has the middleware renamed its threads?'
    seen = {}
    t = threading.Thread(target=lambda: seen.update(applied=apply_priority(10)))
    t.start()
    t.join()
    applied, line = seen['applied']
    try:
        assert applied and line == (f'hot path at SCHED_FIFO priority 10 with {len(tids)} '
                                    'middleware threads (dds.*)')
        assert all(os.sched_getscheduler(tid) == os.SCHED_FIFO for tid in tids)
        assert os.sched_getscheduler(0) == os.SCHED_OTHER
    finally:                  # the rest of the session's participants at normal priority
        for tid in tids:
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
