"""
The hot path without DDS: rclpy's private names it uses exist, and its thread priority.

`dob_control.ros.hot_path` uses what rclpy's own executors use and documents nowhere:
``rclpy_implementation.WaitSet`` (its constructor, ``clear_entities``, ``add_subscription``,
``wait``, ``get_ready_entities``), ``Subscription.handle.take_message``; an rclpy upgrade
that drops a name fails here. test/integration/test_hot_path_dds.py runs each over real DDS.
"""
import os
import threading

import pytest
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from dob_control.ros import hot_path
from dob_control.ros.hot_path import apply_priority


def test_the_private_names_exist():
    for name in ('clear_entities', 'add_subscription', 'wait', 'get_ready_entities'):
        assert hasattr(_rclpy.WaitSet, name), f'rclpy WaitSet lost {name}'
    assert hasattr(_rclpy.Subscription, 'take_message'), 'rclpy Subscription lost take_message'


def test_priority_zero_is_left_alone_and_a_refusal_says_why(monkeypatch):
    assert apply_priority(0) == (True, '')

    def refuse(*_):
        raise PermissionError(1, 'Operation not permitted')
    monkeypatch.setattr(hot_path.os, 'sched_setscheduler', refuse)   # an unprivileged process
    applied, line = apply_priority(80)
    assert not applied
    assert line.startswith('rt_priority 80 not applied ([Errno 1] Operation not permitted)')
    assert 'CAP_SYS_NICE' in line and 'normal priority' in line


@pytest.mark.skipif(os.geteuid() != 0, reason='SCHED_FIFO needs root here')
def test_priority_applies_to_the_calling_thread_only():
    seen = {}

    def worker():
        seen['applied'] = apply_priority(10, middleware=False)
        seen['policy'] = os.sched_getscheduler(0)

    t = threading.Thread(target=worker)
    t.start()
    t.join()
    assert seen['applied'] == (True, 'hot path at SCHED_FIFO priority 10')
    assert seen['policy'] == os.SCHED_FIFO
    assert os.sched_getscheduler(0) == os.SCHED_OTHER      # this (main) thread unchanged


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason='OpenBLAS starts no worker on one core')
def test_nodes_run_numpy_with_one_blas_thread():
    """The executables' launcher, before the node imports numpy, leaves OpenBLAS one thread."""
    import subprocess
    import sys
    count = ('import os, sys\n'
             'if sys.argv[1] == "entry":\n'
             '    from dob_control.ros.launcher import prepare_process\n'
             '    prepare_process()\n'
             'import numpy\n'
             'numpy.ones((64, 64)) @ numpy.ones((64, 64))\n'
             'import threading\n'      # native threads that are not Python's (the wake-up one)
             'print(os.environ.get("OPENBLAS_NUM_THREADS"),\n'
             '      len(os.listdir("/proc/self/task")) - threading.active_count())')
    env = {k: v for k, v in os.environ.items() if k != 'OPENBLAS_NUM_THREADS'}

    def run(arg):
        out = subprocess.run([sys.executable, '-c', count, arg], env=env, check=True,
                             capture_output=True, text=True).stdout.split()
        return out[0], int(out[1])
    (blas_entry, threads_entry), (blas_plain, threads_plain) = run('entry'), run('plain')
    assert blas_entry == '1' and blas_plain == 'None'
    assert threads_entry < threads_plain      # no OpenBLAS worker thread
