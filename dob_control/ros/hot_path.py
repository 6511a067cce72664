"""
The nodes' hot path: one dedicated thread, nothing on it but take -> compute -> publish.

rclpy's ``SingleThreadedExecutor`` rebuilds its wait set in Python at every wake-up (about
100 us to reach one callback here, against about 20 us for a loop on a fixed wait set), and
every subscription, timer, service and guard condition of the node adds to that. So both
nodes run the subscriptions the loop depends on on a `HotPath`: a thread of its own that
waits on a wait set of those subscriptions only, takes their messages and calls the node's
handler with ``(message, info)`` (``info``: rmw's message info, with ``source_timestamp``
and ``received_timestamp`` in ns). The node's executor, on the main thread, keeps
everything else: parameter services, timers, ``/diagnostics``, logging. What the hot path
has to hand over to it (a line to log, a status to publish) goes through a `Handoff`: a
queue and a guard condition that wakes the executor.

``rt_priority`` > 0 puts the hot thread under ``SCHED_FIFO`` at that priority, with the
middleware threads that deliver its messages (Fast DDS's ``dds.*``; `apply_priority` says
why), never the executor's thread; a process that may not (no ``CAP_SYS_NICE``, which
root normally has, and no ``rtprio`` limit) keeps normal scheduling and says so in one
line. The interpreter's switch interval is shortened so that the executor thread hands the
GIL over within 0.2 ms when the hot thread wakes.

Private rclpy API
-----------------
rclpy has no public wait set: the wait set and the take are the ones its executors use
(``rclpy.impl.implementation_singleton.rclpy_implementation``: ``WaitSet``,
``Subscription.take_message``; ``Context.handle``, ``Subscription.handle``). They are used
here and nowhere else; ``test/unit/test_hot_path.py`` exercises each of them, so an rclpy upgrade
that changes them fails that test by name rather than a node at run time.
"""
from __future__ import annotations

import os
import sys
import threading
from collections import deque

from rclpy.callback_groups import CallbackGroup
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from dob_control.common.robot_fault import ERROR, OK, WARN

SWITCH_INTERVAL_S = 2e-4
"""The GIL's switch interval while a hot path runs (Python's default is 5 ms)."""
STOP_POLL_S = 0.05
"""The longest a hot-path wait lasts: how soon the thread sees `HotPath.stop`."""


class _NotTheExecutors(CallbackGroup):
    """Entities the executor must leave alone: the hot-path thread takes them itself."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


def _never_called(_msg) -> None:   # the executor never runs these subscriptions' callbacks
    raise AssertionError('a hot-path subscription was run by the executor')


MIDDLEWARE_THREAD_PREFIX = 'dds.'
"""How Fast DDS names its threads (receive ``dds.shm.<port>``/``dds.udp.<port>``, events
``dds.ev``, ...): the threads that carry the hot path's messages."""


def middleware_threads(prefix: str = MIDDLEWARE_THREAD_PREFIX) -> list[int]:
    """Return the thread ids of this process whose name starts with `prefix` (Linux)."""
    tids = []
    try:
        for task in os.scandir('/proc/self/task'):
            try:
                with open(f'{task.path}/comm') as f:
                    if f.read().startswith(prefix):
                        tids.append(int(task.name))
            except OSError:          # a thread that just ended
                continue
    except OSError:
        return []
    return sorted(tids)


def apply_priority(priority: int, middleware: bool = True) -> tuple[bool, str]:
    """
    Put the calling thread under ``SCHED_FIFO`` at `priority` (0: leave it).

    With `middleware`, the middleware's threads too (`middleware_threads`): a message to the
    hot path goes through them, and at normal priority they were the tail (500 Hz, p99 of
    the measurement-to-command latency 2.6 ms with the hot threads alone at SCHED_FIFO 80,
    0.8-1.2 ms with these as well). The executor's thread (parameters, /diagnostics,
    logging) keeps normal scheduling.

    Returns ``(applied, line)``: the line says what was done, or why not (the process lacks
    the privilege); ``(True, '')`` for priority 0.
    """
    if priority <= 0:
        return True, ''
    param = os.sched_param(priority)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, param)   # 0: this thread
    except (OSError, AttributeError) as exc:
        return False, (f'rt_priority {priority} not applied ({exc}): this process may not use '
                       'SCHED_FIFO (it needs CAP_SYS_NICE, which root normally has, or an '
                       'rtprio limit, e.g. in /etc/security/limits.conf); the hot path runs at '
                       'normal priority')
    done = 0
    for tid in middleware_threads() if middleware else ():
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, param)
            done += 1
        except OSError:
            continue
    extra = (f' with {done} middleware threads ({MIDDLEWARE_THREAD_PREFIX}*)' if done else
             ' (no middleware threads named ' + MIDDLEWARE_THREAD_PREFIX + '*: '
             'only the hot thread)' if middleware else '')
    return True, f'hot path at SCHED_FIFO priority {priority}{extra}'


class HotPath:
    """
    A thread waiting on a fixed set of subscriptions of `node` (see the module docstring).

    Create the subscriptions with `subscription`, then `start` a loop; the loop calls
    `wait` and `take_ready` (or `take` on one subscription) and checks `stopping`.
    """

    def __init__(self, node, name: str):
        self.node = node
        self.name = name
        self._subs: list = []        # (handle, message type, handler, raw)
        self.subscriptions: list = []  # the rclpy Subscription objects, in the same order
        self._group = _NotTheExecutors()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._ws = None

    def subscription(self, msg_type, topic: str, qos, handler, raw: bool = False):
        """
        Subscribe `topic` for the hot path: `handler(msg, info)` runs on its thread.

        With `raw` the handler gets the message's serialized bytes (`dob_control.ros.cdr`
        reads the hot path's two layouts in about 1 us, rclpy's conversion takes 25 us).
        """
        sub = self.node.create_subscription(
            msg_type, topic, _never_called, qos, callback_group=self._group,
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
        self._subs.append((sub.handle, msg_type, handler, raw))
        self.subscriptions.append(sub)
        return sub

    def _wait_set(self):
        return _rclpy.WaitSet(len(self._subs), 0, 0, 0, 0, 0, self.node.context.handle)

    # ---- on the hot thread ---------------------------------------------------------------
    def wait(self, timeout_s: float) -> list[int]:
        """Wait up to `timeout_s` (s) for a message; return the indices of the ready ones."""
        ws = self._ws
        if ws is None:        # a hot path used without its thread (tests, probes)
            ws = self._ws = self._wait_set()
        ws.clear_entities()
        for handle, *_ in self._subs:
            ws.add_subscription(handle)
        ws.wait(max(int(min(timeout_s, STOP_POLL_S) * 1e9), 0))
        ready = ws.get_ready_entities('subscription')
        if not ready:
            return []
        return [i for i, (handle, *_) in enumerate(self._subs) if handle.pointer in ready]

    def take(self, index: int):
        """Yield ``(msg, info)`` for every message waiting on subscription `index`."""
        handle, msg_type, _, raw = self._subs[index]
        while True:
            taken = handle.take_message(msg_type, raw)
            if taken is None:
                return
            yield taken

    def take_ready(self, ready) -> None:
        """Take every message of the subscriptions `ready` and call their handlers."""
        for i in ready:
            handler = self._subs[i][2]
            for msg, info in self.take(i):
                handler(msg, info)

    def spin(self) -> None:
        """Run the plain hot loop: wait, take, handle, until `stop`."""
        while not self.stopping:
            ready = self.wait(STOP_POLL_S)
            if ready:
                self.take_ready(ready)

    @property
    def stopping(self) -> bool:
        return self._stop.is_set() or not self.node.context.ok()

    # ---- from the node -------------------------------------------------------------------
    def start(self, loop=None, priority: int = 0, report=None) -> None:
        """
        Run `loop()` (default `spin`) on the hot thread, under `priority` (``rt_priority``).

        `report(applied, line)` receives `apply_priority`'s outcome (from the thread, once, at
        its start; not called for priority 0).
        """
        self._ws = self._wait_set()
        sys.setswitchinterval(SWITCH_INTERVAL_S)

        def run():
            applied, line = apply_priority(priority)
            if line and report is not None:
                report(applied, line)
            (loop or self.spin)()

        self._thread = threading.Thread(target=run, name=self.name, daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 1.0) -> None:
        """Ask the loop to end and wait up to `timeout_s` (s) for it."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout_s)


class Handoff:
    """
    Work the hot path hands to the node's executor.

    `post` queues it, a guard condition wakes the executor, which runs everything queued in
    order.
    """

    def __init__(self, node):
        self._queue: deque = deque()
        self._logger = node.get_logger()
        self._guard = node.create_guard_condition(self._run)

    def log_priority(self, applied: bool, line: str) -> None:
        """`HotPath.start`'s `report`: the priority line, logged by the executor."""
        self.log(OK if applied else WARN, line)

    def log(self, level: int, text: str) -> None:
        """From any thread: `write` `text` at `level` on the executor's thread, soon."""
        self.post(self.write, level, text)

    def write(self, level: int, text: str) -> None:
        """
        Log `text` now at `level` (`robot_fault`'s ``OK``: info, ``WARN``, ``ERROR`` or worse).

        One call site per severity: rclpy refuses a site whose severity changes.
        """
        if level >= ERROR:
            self._logger.error(text)
        elif level == OK:
            self._logger.info(text)
        else:
            self._logger.warning(text)

    def post(self, fn, *args) -> None:
        """Run ``fn(*args)`` on the executor's thread, soon (thread-safe; never blocks)."""
        self._queue.append((fn, args))
        self._guard.trigger()

    def _run(self) -> None:
        while self._queue:
            fn, args = self._queue.popleft()
            try:
                fn(*args)
            except Exception as exc:  # noqa: BLE001 - the executor must not die of it
                self._logger.error(f'hot-path hand-off {fn.__name__}: {exc!r}')


__all__ = ['HotPath', 'Handoff', 'apply_priority', 'middleware_threads', 'SWITCH_INTERVAL_S',
           'STOP_POLL_S', 'MIDDLEWARE_THREAD_PREFIX']
