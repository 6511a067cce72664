"""
Starting the installed node executables as real processes, and a test node to talk to them.

Every test that starts nodes goes through `NodeProcess` (resolved through the ament index, the
same lookup `ros2 run dob_control <exe>` does) and `GraphProbe` (a real rclpy node on the
session's private domain). Nothing here sleeps a fixed time to wait for discovery: it polls the
ROS graph. Time-outs bound the waiting only; no test asserts on wall-clock time.

Every process is started as the leader of a session and process group of its own and stopped
with its whole group (`stop_group`): what it started dies with it (a node under a wrapper
such as ``ros2 run``, which passes no signal on, would otherwise live on), and a Ctrl-C of the
test session does not reach it before its stop does.
"""
from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

from ament_index_python.packages import get_package_prefix

PACKAGE = 'dob_control'
_STARTED: list['NodeProcess'] = []


def executable_path(exe: str) -> Path:
    """Where `ros2 run dob_control <exe>` finds the executable (prefix/lib/<package>/<exe>)."""
    path = Path(get_package_prefix(PACKAGE)) / 'lib' / PACKAGE / exe
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f'{path} is not an executable; run `make setup`')
    return path


def group_running(pgid: int) -> bool:
    """
    Return whether a process of process group ``pgid`` runs (the leader or what it started).

    Zombies do not count (this machine's init never reaps orphans). Linux ``/proc``; where it
    is missing, whether ``killpg(pgid, 0)`` reaches the group.
    """
    proc = Path('/proc')
    if not (proc / 'self' / 'stat').exists():
        try:
            os.killpg(pgid, 0)
        except OSError:
            return False
        return True
    for d in proc.iterdir():
        if not d.name.isdigit():
            continue
        try:
            fields = (d / 'stat').read_text().rsplit(')', 1)[1].split()
        except (OSError, IndexError):
            continue
        if fields[0] not in 'ZX' and int(fields[2]) == pgid:
            return True
    return False


def _signal_group(pgid: int, sig: int) -> None:
    try:
        os.killpg(pgid, sig)
    except OSError:          # the group is gone
        pass


def stop_group(proc: subprocess.Popen, timeout: float = 30.0,
               sig: int = signal.SIGINT) -> int | None:
    """
    Stop the process group that ``proc`` leads (started with ``start_new_session=True``).

    ``sig`` to the whole group, then a wait of up to ``timeout`` s until the leader has exited
    and no other process of the group runs; SIGKILL to the group if not, and the leader is
    reaped. Nothing is sent once the leader is reaped and the group empty (its id could then
    be another's). Returns the leader's exit status (negative: killed by that signal).
    """
    pgid = proc.pid
    if proc.poll() is not None and not group_running(pgid):
        return proc.returncode
    _signal_group(pgid, sig)
    deadline = time.monotonic() + timeout
    while proc.poll() is None or group_running(pgid):
        if time.monotonic() >= deadline:
            _signal_group(pgid, signal.SIGKILL)
            proc.wait(timeout)
            break
        time.sleep(0.02)
    return proc.returncode


class NodeProcess:
    """One installed executable started as the leader of its own process group."""

    def __init__(self, exe: str, *args: str, params: dict | None = None,
                 log_dir: Path | None = None, ros_args: list[str] | None = None):
        cmd = [str(executable_path(exe)), *args, '--ros-args']
        for name, value in (params or {}).items():
            cmd += ['-p', f'{name}:={_param_literal(value)}']
        cmd += list(ros_args or [])
        self.cmd = cmd
        log_dir = Path(log_dir or os.environ.get('DOB_TEST_LOG_DIR', '/tmp'))
        log_dir.mkdir(parents=True, exist_ok=True)
        self.log_path = log_dir / f'{exe}-{os.getpid()}-{len(_STARTED)}.log'
        self._log = open(self.log_path, 'wb')
        self.proc = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True)
        _STARTED.append(self)

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def log(self) -> str:
        if not self._log.closed:      # still running: flush what it wrote so far
            self._log.flush()
        return self.log_path.read_text(errors='replace')

    def caught_signals(self) -> set[int]:
        """
        Return the signals the process has a handler for now (Linux /proc SigCgt).

        Empty once it has exited or where /proc is missing.
        """
        try:
            text = Path(f'/proc/{self.pid}/status').read_text()
        except OSError:
            return set()
        for line in text.splitlines():
            if line.startswith('SigCgt:'):
                mask = int(line.split()[1], 16)
                return {n + 1 for n in range(64) if mask >> n & 1}
        return set()

    def wait_until_catching(self, sig: int = signal.SIGTERM, timeout: float = 60.0) -> bool:
        """
        Poll until the process handles `sig`; False if it exited or `timeout` s passed.

        Handling `sig` means the nodes' own SIGINT/SIGTERM handling of dob_control.ros.entry is
        installed.
        """
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and self.alive():
            if sig in self.caught_signals():
                return True
            time.sleep(0.01)
        return False

    def stop(self, timeout: float = 30.0, sig: int = signal.SIGINT) -> int | None:
        """
        SIGINT (a clean shutdown, as Ctrl-C; or `sig`) to its group, SIGKILL after `timeout` s.

        The timeout is generous: a loaded machine can take a while to finalise a recording
        (`stop_group`). Returns the exit status (negative: killed by that signal).
        """
        stop_group(self.proc, timeout, sig)
        if not self._log.closed:
            self._log.close()
        return self.proc.returncode

    def kill(self) -> None:
        """SIGKILL to its group at once (a recorder killed mid-run); the process is reaped."""
        stop_group(self.proc, 10.0, signal.SIGKILL)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()


def stop_all() -> None:
    """Stop every process this test session started (also after a failure)."""
    while _STARTED:
        _STARTED.pop().stop()


def _param_literal(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ','.join(_param_literal(v) for v in value) + ']'
    if isinstance(value, str):
        return value
    return repr(value)


class GraphProbe:
    """A real rclpy node on the test's domain, spun by hand so tests control every step."""

    def __init__(self, name: str = 'test_probe'):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_once(self, timeout: float = 0.01) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def spin_until(self, predicate, timeout: float, what: str = 'condition'):
        """Spin until predicate() is truthy; raise TimeoutError naming `what` otherwise."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            result = predicate()
            if result:
                return result
            self.spin_once(0.01)
        raise TimeoutError(f'timed out after {timeout} s waiting for {what}')

    def wait_for_node(self, full_name: str, timeout: float = 30.0) -> None:
        """Poll the graph until a node called `full_name` (e.g. '/robot_emulator') is seen."""
        def seen():
            names = self.node.get_node_names_and_namespaces()
            return any((ns.rstrip('/') + '/' + n) == full_name for n, ns in names)
        self.spin_until(seen, timeout, f'node {full_name} in the graph')

    def wait_for_subscriber(self, publisher, timeout: float = 30.0) -> None:
        self.spin_until(lambda: publisher.get_subscription_count() > 0, timeout,
                        f'a subscriber on {publisher.topic_name}')

    def wait_for_publisher(self, topic: str, timeout: float = 30.0) -> None:
        self.spin_until(lambda: self.node.count_publishers(topic) > 0, timeout,
                        f'a publisher on {topic}')

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.shutdown(context=self.context)
