"""
Two "hosts" on one machine: two Linux network namespaces joined by a veth pair.

`HostPair` (a context manager) makes namespaces ``dob<pid><tag><n>a`` / ``...b``, each with
``lo`` up and one end of a veth pair (created inside the namespaces, so no interface ever
appears on the real host) on a private /30 that exists only there, plus a route for
multicast on the veth: Fast DDS sends its SPDP announcements to 239.255.0.1, and in a
namespace with no route covering it (no multicast, no default route) it discovers nothing,
not even its ROS_STATIC_PEERS (Fast DDS 2.14 here). ``route='no-multicast'`` blackholes
multicast instead (sends succeed, nothing crosses) and adds a default route on the veth:
static peers are then all discovery has. On exit, or on any failure, every process started
through it is stopped with its process group (SIGINT, then SIGKILL after a bounded wait) and
both namespaces are deleted (which deletes the veth).

`unavailable()` says why namespaces cannot be made here (None when they can): tests skip on
it. Names carry the PID and a per-process counter, the subnet the PID, so two suites side by
side never clash; traffic never leaves the namespaces (the veth leads only to the other one).
`step_experiment` runs the lockstep step experiment with each node on the host it is told.
"""
from __future__ import annotations

import itertools
import json
import os
import re
import shutil
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

from ros_harness import stop_group

_COUNTER = itertools.count()


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(['ip', *args], capture_output=True, text=True, timeout=30,
                          check=check, stdin=subprocess.DEVNULL)


def unavailable() -> str | None:
    """Why two network namespaces with a veth pair cannot be made here, or None."""
    if not shutil.which('ip'):
        return 'the `ip` command (iproute2) is not installed'
    if os.geteuid() != 0:
        return ('network namespaces need root (CAP_SYS_ADMIN + CAP_NET_ADMIN); '
                f'running as uid {os.geteuid()}')
    try:
        with HostPair(tag='probe'):
            pass
    except (OSError, subprocess.SubprocessError) as exc:
        detail = getattr(exc, 'stderr', '') or str(exc)
        return f'cannot make network namespaces / a veth pair here: {detail.strip()}'
    return None


class HostPair:
    """Namespaces ``a`` and ``b`` joined by a veth; ``addr['a']``, ``addr['b']`` their IPs."""

    def __init__(self, tag: str = '', route: str = 'multicast'):
        pid, n = os.getpid(), next(_COUNTER)
        tag = f'{tag}{n}' if tag else str(n)
        self.ns = {'a': f'dob{pid}{tag}a', 'b': f'dob{pid}{tag}b'}
        self.dev = {'a': 'veth-a', 'b': 'veth-b'}   # names inside the namespaces only
        # a /30 of 10.0.0.0/8 from the pid (pid_max <= 2**22: unique per process); pairs of
        # one process share it, harmlessly: each pair's addresses exist only in its namespaces
        base = (10 << 24) + (pid * 4) % (1 << 24)
        self.addr = {'a': _dotted(base + 1), 'b': _dotted(base + 2)}
        self.prefix = 30
        # 'multicast': 224.0.0.0/4 on the veth (SPDP multicast crosses);  'no-multicast': the
        # same blackholed (sends succeed, nothing crosses: static peers only) plus a default
        # route on the veth (it leads only to the other namespace)
        if route not in ('multicast', 'no-multicast'):
            raise ValueError(f'route {route!r}: multicast or no-multicast')
        self.route = route
        self._procs: list[subprocess.Popen] = []
        self._made: list[str] = []

    # ---- set-up / tear-down -------------------------------------------------------------
    def __enter__(self) -> 'HostPair':
        try:
            for side in 'ab':
                _ip('netns', 'add', self.ns[side])
                self._made.append(self.ns[side])
            _ip('link', 'add', self.dev['a'], 'netns', self.ns['a'], 'type', 'veth',
                'peer', 'name', self.dev['b'], 'netns', self.ns['b'])
            for side in 'ab':
                ns, dev = self.ns[side], self.dev[side]
                _ip('-n', ns, 'link', 'set', 'lo', 'up')
                _ip('-n', ns, 'addr', 'add', f'{self.addr[side]}/{self.prefix}', 'dev', dev)
                _ip('-n', ns, 'link', 'set', dev, 'up')
                if self.route == 'multicast':
                    _ip('-n', ns, 'route', 'add', '224.0.0.0/4', 'dev', dev)
                else:
                    _ip('-n', ns, 'route', 'add', 'blackhole', '224.0.0.0/4')
                    _ip('-n', ns, 'route', 'add', 'default', 'dev', dev)
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop every process started here (by process group), then delete the namespaces."""
        while self._procs:
            stop(self._procs.pop())
        while self._made:
            _ip('netns', 'del', self._made.pop(), check=False)

    # ---- processes ----------------------------------------------------------------------
    def popen(self, side: str, cmd: list[str], env: dict, log: Path) -> subprocess.Popen:
        """
        Start `cmd` in namespace `side` ('a' or 'b') in a session of its own, output to `log`.

        It is stopped by `close()` if still running.
        """
        with open(log, 'wb') as out:
            proc = subprocess.Popen(['ip', 'netns', 'exec', self.ns[side], *cmd], env=env,
                                    stdout=out, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, start_new_session=True)
        self._procs.append(proc)
        return proc

    def tx_bytes(self, side: str) -> int:
        """Bytes sent on the veth end of `side` so far (what crossed the "network")."""
        out = _ip('-n', self.ns[side], '-s', '-j', 'link', 'show', self.dev[side]).stdout
        return int(json.loads(out)[0]['stats64']['tx']['bytes'])


def stop(proc: subprocess.Popen, timeout: float = 20.0) -> int | None:
    """
    SIGINT to its process group (a clean shutdown, as Ctrl-C), SIGKILL after `timeout` s.

    `ip netns exec` execs the command, so the group's leader is the node itself.
    """
    return stop_group(proc, timeout, signal.SIGINT)


def wait_all(procs, timeout: float) -> bool:
    """Poll until every process has exited (True) or `timeout` s passed (False)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if all(p.poll() is not None for p in procs):
            return True
        time.sleep(0.05)
    return False


def _dotted(n: int) -> str:
    return '.'.join(str(n >> s & 255) for s in (24, 16, 8, 0))


# ---- ROS processes on the two hosts ---------------------------------------------------------
def ros_env(discovery_range: str = 'SUBNET', static_peers: str | None = None,
            base: dict | None = None) -> dict:
    """
    Return the environment of a node on one of the hosts.

    The caller's ROS_DOMAIN_ID (a test session's private one), discovery over the subnet (multicast
    across the veth), and ROS_STATIC_PEERS only when given.
    """
    env = dict(os.environ if base is None else base)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = discovery_range
    env.pop('ROS_STATIC_PEERS', None)
    if static_peers:
        env['ROS_STATIC_PEERS'] = static_peers
    env.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '0')
    return env


def udp_stats(pair: HostPair, side: str) -> dict[str, int]:
    """
    Return the UDP counters of namespace `side` (/proc/net/snmp is per network namespace).

    RcvbufErrors counts datagrams dropped because a socket's receive buffer was full.
    """
    text = subprocess.run(['ip', 'netns', 'exec', pair.ns[side], 'cat', '/proc/net/snmp'],
                          capture_output=True, text=True, timeout=30, check=True).stdout
    rows = [line.split()[1:] for line in text.splitlines() if line.startswith('Udp:')]
    return {k: int(v) for k, v in zip(rows[0], rows[1])}


# ---- a lockstep step experiment placed on the hosts ---------------------------------------
SOCKETS = 'UDPv4?sockets_size=4194304'
"""FASTDDS_BUILTIN_TRANSPORTS for every node of a recorded experiment: UDP only, 4 MB socket
buffers. The nodes' publishers keep the last 10 samples; the recorder (identification) falls
behind the lockstep pace for a moment on a loaded machine, and what overflows its receive
queue is lost for good (the writer has dropped it before the repair request comes): a
recording with holes and exit status 0. Fast DDS's defaults overflow first: the kernel's
208 kB UDP buffer (across the veth: RcvbufErrors, 26-38-step holes in /robot/*) and the
shared-memory port of 512 messages (same host: an 84-step hole in the controller's topics).
4 MB (the kernel doubles it; capped at net.core.rmem_max) holds seconds of traffic. Honoured
with SUBNET discovery; ignored with LOCALHOST (docs/reference.md §7)."""

LOG_FORMAT = '[{severity}] [{time}] [{name}]: {message}'   # rcutils' default, made explicit


@dataclass
class StepRun:
    path: Path                 # the recording
    code: int | None           # identification's exit status
    logs: dict                 # executable -> log path
    t_start: float             # monotonic time the processes were started
    t_start_wall: float = 0.0  # the same on the wall clock (log lines carry wall time)
    wall: dict = field(default_factory=dict)    # identification log events, wall clock [s]
    tx_bytes: dict = field(default_factory=dict)  # per namespace: sent on its veth end
    udp: dict = field(default_factory=dict)     # per namespace: UDP counters at the end

    def steps_per_s(self, rate_hz: float = 500.0) -> float:
        """
        Lockstep speed: simulated steps over wall time.

        From identification's "step experiment: ..." line (both nodes found, reference about to go
        out) to its "run ends at" line.
        """
        steps = self.wall['end_sim_s'] * rate_hz
        return steps / (self.wall['end'] - self.wall['start'])

    def ready_s(self) -> float:
        """
        From starting the three processes to identification having found both nodes [s].

        Found: graph discovery seen from B plus their parameter services.
        """
        return self.wall['start'] - self.t_start_wall


def node_cmd(exe: str, params: dict, params_file: Path | None = None) -> list[str]:
    from ros_harness import _param_literal, executable_path
    cmd = [str(executable_path(exe)), '--ros-args']
    if params_file is not None:
        cmd += ['--params-file', str(params_file)]
    for name, value in params.items():
        cmd += ['-p', f'{name}:={_param_literal(value)}']
    return cmd


def step_experiment(pair: HostPair, placement: dict, out_dir: Path, *, env: dict,
                    preset: str = 'realistic', seed: int = 7, step_time_s: float = 1.0,
                    duration_s: float = 3.0, timeout: float = 120.0) -> StepRun:
    """
    Run robot_emulator, dob_controller and identification, each on its host, all at once.

    robot_emulator (lockstep), dob_controller (config/dob_proposed.yaml, reference timeout off) and
    identification (step mode, recording `out_dir`/run.mcap), each started in the namespace
    `placement[exe]` names ('a' or 'b'): identification waits for both nodes' parameters, the
    controller commands nothing before the first reference. Waits at most `timeout` s for
    identification to exit; stops all three by PID.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    env = dict(env, RCUTILS_CONSOLE_OUTPUT_FORMAT=LOG_FORMAT)
    config = Path(__file__).resolve().parent.parent / 'config'
    cmds = {
        'robot_emulator': node_cmd('robot_emulator', dict(
            lockstep=True, preset=preset, seed=seed, lockstep_timeout_s=5.0)),
        'dob_controller': node_cmd('dob_controller', dict(
            reference_timeout_s=0.0, measurement_timeout_s=5.0),
            params_file=config / 'dob_proposed.yaml'),
        'identification': node_cmd('identification', dict(
            experiment='step', step_direction=[1.0, 0.0, 0.0], step_velocity=0.0393,
            step_time_s=step_time_s,
            duration_s=duration_s, output_dir=str(out_dir), file_prefix='run',
            wait_timeout_s=60.0)),
    }
    logs = {exe: out_dir / f'{exe}.log' for exe in cmds}
    tx0 = {side: pair.tx_bytes(side) for side in 'ab'}
    t_start, t_start_wall = time.monotonic(), time.time()
    procs = {exe: pair.popen(placement[exe], cmd, env, logs[exe]) for exe, cmd in cmds.items()}
    ident = procs['identification']
    deadline = time.monotonic() + timeout
    while ident.poll() is None and time.monotonic() < deadline:
        dead = [exe for exe, p in procs.items() if p.poll() is not None]
        if dead:
            break
        time.sleep(0.05)
    code = ident.poll()
    others = [p for exe, p in procs.items() if exe != 'identification']
    for p in (*others, ident):
        stop(p)
    run = StepRun(out_dir / 'run.mcap', code, logs, t_start, t_start_wall,
                  tx_bytes={s: pair.tx_bytes(s) - tx0[s] for s in 'ab'},
                  udp={s: udp_stats(pair, s) for s in 'ab'})
    run.wall = _ident_events(logs['identification'])
    return run


def _ident_events(log: Path) -> dict:
    """Wall times of identification's start-of-run and end-of-run log lines."""
    ev = {}
    for line in log.read_text(errors='replace').splitlines():
        m = re.match(r'\[\w+\] \[(\d+\.\d+)\] \[identification\]: (.*)', line)
        if not m:
            continue
        t, text = float(m.group(1)), m.group(2)
        if text.startswith('step experiment: Vr'):
            ev['start'] = t
        e = re.match(r'step experiment: run ends at ([\d.]+) s', text)
        if e:
            ev['end'], ev['end_sim_s'] = t, float(e.group(1))
    return ev


def log_tails(run: StepRun, n: int = 1500) -> str:
    return '\n'.join(f'--- {exe} ({p}):\n{p.read_text(errors="replace")[-n:]}'
                     for exe, p in run.logs.items() if p.exists())
