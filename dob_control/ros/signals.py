"""
SIGINT and SIGTERM in a node executable: recorded, never raised; and the waits that see them.

rclpy's own SIGINT/SIGTERM handlers are not installed
(``SignalHandlerOptions.NO``): they raise ``KeyboardInterrupt`` in the main thread wherever
it is, which inside an rclpy C call (``take_message``, node creation) surfaces as a
``RuntimeError`` or ``RCLError`` with exit status 1, or shut the context down under a node
that is being built. Instead `install_signal_handlers` (called by the executables' launcher,
`dob_control.ros.launcher`, before the node's module is imported, and by `run_node`; a
process that only imports this module keeps its Ctrl-C) installs a Python handler that only
*records* the signal, and wakes the executor through a wake-up pipe
(``signal.set_wakeup_fd``) read by a small thread. Nothing is ever raised asynchronously:
the spin loop of `run_node` and the waits of a node (`sleep`, `wait_until`,
`spin_until_done`, `check_stop`) see the request at a point of their choosing, the node's
``close()`` runs (recorders finalise their files there), the node is destroyed, rclpy is
shut down and the process exits with 130 (SIGINT) or 143 (SIGTERM). Further signals while
stopping and exiting are ignored (the shutdown is bounded; SIGKILL still works and a
recording keeps every completed chunk). Once the handlers are installed, SIGINT and SIGTERM
are unblocked: the node executables of an ament prefix laid out by
scripts/install_ament_prefix.sh (the venv) start Python with both blocked (``env
--block-signal``), so that a Ctrl-C during Python's start-up (its ``site`` import, where the
venv's rclpy wheels re-execute the interpreter) or the executable module's imports stays
pending until here and then ends the node like any other: quietly, exit status 130 (143).
Started otherwise (a colcon build's console script), a signal that arrives before the
launcher has installed the handlers ends the process the default way: by the signal (a
shell's 130), with Python's ``KeyboardInterrupt`` traceback if it came during an import.
"""
from __future__ import annotations

import os
import signal
import threading
import time

from dob_control.ros.exit_status import EXIT_SIGNAL_BASE


HANDLED_SIGNALS = (signal.SIGINT, signal.SIGTERM)


POLL_S = 0.1
"""Longest a wait of this module sleeps before looking at a stop request again, s."""


class Interrupted(BaseException):
    """
    Raised by `check_stop` (never by a signal handler) when SIGINT/SIGTERM was received.

    A `BaseException`, like `KeyboardInterrupt`, so that ``except Exception`` in a node does
    not swallow it; `run_node` turns it into exit status 128 + signal number.
    """

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


class _StopState:

    def __init__(self):
        self.signum: int | None = None
        self.executors: list = []        # woken when a signal arrives
        self.installed = False
        self.wakeup = False              # the wake-up pipe and its thread are running


_STATE = _StopState()


def stop_requested() -> int | None:
    """Return the number of the first SIGINT/SIGTERM received, or None."""
    return _STATE.signum


def exit_code_for(signum: int) -> int:
    """Exit status of a process stopped by ``signum``: 128 + signum (130, 143)."""
    return EXIT_SIGNAL_BASE + int(signum)


def check_stop() -> None:
    """Raise `Interrupted` if a stop was requested (call it at safe points of long work)."""
    if _STATE.signum is not None:
        raise Interrupted(_STATE.signum)


def _request(signum: int) -> None:
    if _STATE.signum is None:
        _STATE.signum = int(signum)
    for ex in list(_STATE.executors):
        try:
            ex.wake()
        except Exception:  # noqa: BLE001 - an executor already shut down
            pass


def _on_signal(signum, _frame) -> None:
    """
    Python-level handler (main thread, between bytecodes): never raises.

    With the wake-up pipe it leaves the recording to the pipe's reader, which sees the signals in
    the order they arrived (Python runs pending handlers in signal-number order, so SIGTERM then
    SIGINT would otherwise read as SIGINT).
    """
    if not _STATE.wakeup:
        _request(signum)


def _wakeup_reader(fd: int) -> None:
    """
    Thread: wake the executors when a signal arrives, so the spin loop sees the request.

    The C-level handler writes each signal's number into the pipe even while the main thread waits
    inside rcl.
    """
    while True:
        try:
            data = os.read(fd, 64)
        except InterruptedError:
            continue
        except OSError:
            return
        if not data:
            return
        for signum in data:
            if signum in HANDLED_SIGNALS:
                _request(signum)


def install_signal_handlers() -> None:
    """
    Install the recording SIGINT/SIGTERM handlers and the wake-up pipe, then unblock both.

    Idempotent; only from the main thread (elsewhere it does nothing). A signal held blocked
    since start-up (module docstring) is handled then.
    """
    if _STATE.installed or threading.current_thread() is not threading.main_thread():
        return
    for sig in HANDLED_SIGNALS:
        signal.signal(sig, _on_signal)
    _STATE.installed = True
    try:
        try:
            r, w = os.pipe()
            os.set_blocking(w, False)
            signal.set_wakeup_fd(w, warn_on_full_buffer=False)
        except (OSError, ValueError):
            return                       # no wake-up: the spin loop polls instead
        threading.Thread(target=_wakeup_reader, args=(r,), name='signal-wakeup',
                         daemon=True).start()
        _STATE.wakeup = True
    finally:
        # blocked by the launcher during start-up (module docstring): what came since is
        # delivered now, to the handlers above
        signal.pthread_sigmask(signal.SIG_UNBLOCK, HANDLED_SIGNALS)


def watch_executor(executor) -> None:
    """Wake `executor` (its ``wake()``) when a stop is requested, until `unwatch_executor`."""
    _STATE.executors.append(executor)


def unwatch_executor(executor) -> None:
    """Stop waking `executor` on a stop request (nothing if it was not watched)."""
    if executor in _STATE.executors:
        _STATE.executors.remove(executor)


def has_wakeup() -> bool:
    """Whether a signal wakes a waiting executor (else its waits must poll, `POLL_S`)."""
    return _STATE.wakeup


def ignore_signals_while_exiting() -> None:
    """
    Ignore further SIGINT/SIGTERM until the process has exited: the node is closed.

    (Python's finalisation would put SIG_DFL back under a Python handler, and a second Ctrl-C then
    would end the process by the signal instead of its exit status.)
    """
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in HANDLED_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
    _STATE.installed = False


def sleep(seconds: float) -> None:
    """`time.sleep` that returns early (raising `Interrupted`) on a stop request."""
    deadline = time.monotonic() + seconds
    while True:
        check_stop()
        left = deadline - time.monotonic()
        if left <= 0:
            return
        time.sleep(min(left, POLL_S))


def wait_until(predicate, timeout: float, poll: float = 0.05) -> bool:
    """
    Poll ``predicate()`` until true (True) or ``timeout`` s pass (False).

    `Interrupted` on a stop request.
    """
    deadline = time.monotonic() + timeout
    while True:
        check_stop()
        if predicate():
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(min(poll, max(deadline - time.monotonic(), 0.0)))


def spin_until_done(node, future, timeout: float) -> bool:
    """
    Spin ``node`` on rclpy's global executor until ``future`` is done or ``timeout`` s pass.

    True when done, False on the timeout; `Interrupted` on a stop request.
    """
    import rclpy
    executor = rclpy.get_global_executor()
    executor.add_node(node)
    deadline = time.monotonic() + timeout
    while not future.done():
        check_stop()
        left = deadline - time.monotonic()
        if left <= 0 or not node.context.ok():
            return False
        executor.spin_once(timeout_sec=min(left, POLL_S))
    return True
