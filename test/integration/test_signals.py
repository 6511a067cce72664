"""
Ctrl-C (SIGINT) and SIGTERM at random moments.

Every node exits with its documented code and every recording it had open is finalised
(dob_control.ros.entry).

Each executable is stopped by each signal in each state: at start-up, while it waits for the
graph (no robot, no controller), mid-run in a closed lockstep loop, and while the
identification node records (multisine and step mode); 33 stops in all. ``DOB_SIGNAL_ROUNDS=N``
in the environment repeats every combination N times, at other random moments (a soak; the
suite runs 1). The moments are random (the seed is printed) but nothing is asserted about
time: only exit codes, logs and files. The wait
before a stop starts once the process handles SIGTERM (``/proc`` SigCgt), i.e. once the
node's signal handling is installed; `test_a_signal_during_start_up_ends_the_node_quietly`
stops them before that (Python starting, its ``site`` import with the venv's re-exec, the
executable module's imports), where the executables of the venv's ament prefix hold SIGINT
and SIGTERM blocked (scripts/install_ament_prefix.sh). Processes are started in small
parallel batches where they cannot disturb each other.
"""
from __future__ import annotations

import os
import random
import signal
import subprocess
import time
from collections import Counter
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from ros_harness import NodeProcess

SEED = random.SystemRandom().randrange(1 << 30)
RNG = random.Random(SEED)
EXPECTED = {signal.SIGINT: 130, signal.SIGTERM: 143}
TALLY: Counter = Counter()          # (exe, exit code) over the whole module
ROUNDS = int(os.environ.get('DOB_SIGNAL_ROUNDS', '1'))
"""How many times each (state, executable, signal) is stopped (module docstring)."""

SMALL = dict(poses=['1'], axes=[True, False, False], repetitions=1, period_samples=500,
             f_min_hz=1.0, f_max_hz=50.0, settle_s=0.2)
LONG = dict(SMALL, n_periods=40)     # far longer than any stop below waits


def _signal_for(i: int) -> int:
    """SIGINT for even ``i``, SIGTERM for odd."""
    return signal.SIGTERM if i % 2 else signal.SIGINT


@pytest.fixture(scope='module', autouse=True)
def _tally():
    """Print this module's figures at its end (with -s; the report quotes them)."""
    yield
    stops = Counter()
    for (exe, _), n in TALLY.items():
        stops[exe] += n
    print(f'\nseed {SEED}; stops per executable {dict(stops)}; (exe, exit code) '
          f'{dict(sorted(TALLY.items()))}')


def _stops() -> int:
    return sum(TALLY.values())


def _stop_at_random(procs, lo: float, hi: float, sigs) -> list[tuple]:
    """
    Wait until each process handles signals, then a random delay, then its signal.

    Return (process, signal, exit status) per process.
    """
    for p in procs:
        assert p.wait_until_catching(), f'{p.cmd[0]} never installed its handlers:\n' + \
            p.log()[-2000:]
    when = sorted((RNG.uniform(lo, hi), i) for i in range(len(procs)))
    t0 = time.monotonic()
    out = [None] * len(procs)
    for delay, i in when:
        time.sleep(max(0.0, t0 + delay - time.monotonic()))
        procs[i].proc.send_signal(sigs[i])
    for i, p in enumerate(procs):
        if sigs[i] == signal.SIGINT:
            code = p.stop(60.0)        # a second SIGINT at once, as an impatient Ctrl-C
        else:                          # (two different signals pending at once reach the
            try:                       # process in signal-number order: not compared)
                code = p.proc.wait(60.0)
            except subprocess.TimeoutExpired:
                code = p.stop(30.0)
        out[i] = (p, sigs[i], code)
    return out


def _check(results, exe: str) -> None:
    for p, sig, code in results:
        TALLY[(exe, code)] += 1
        log = p.log()
        assert code == EXPECTED[sig], (f'seed {SEED}: {exe} stopped by {sig.name} exited '
                                       f'{code}:\n{log[-3000:]}')
        assert 'Traceback' not in log, f'seed {SEED}: {exe}:\n{log[-3000:]}'


def _check_recordings(directory) -> int:
    """
    Every MCAP file in `directory` is finalised and decodes; returns the number of files.

    Finalised: it has its summary; decodes: every message, with mcap-ros2-support's decoder (not
    ours).
    """
    n = 0
    for path in sorted(directory.glob('*.mcap')):
        n += 1
        with open(path, 'rb') as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            assert summary is not None, f'seed {SEED}: {path} is not finalised'
            count = sum(1 for _ in reader.iter_decoded_messages(log_time_order=False))
        assert count == summary.statistics.message_count, (path, count)
    return n


def test_startup_and_waiting_for_the_graph(tmp_path):
    """
    No robot on the domain.

    The controller waits for measurements, the identification node for the emulator (multisine) or
    the controller (step) to appear.
    """
    kinds = [kind for kind in ('dob_controller', 'ident_multisine', 'ident_step')
             for _ in range(2)] * ROUNDS       # each stopped by SIGINT and by SIGTERM
    before = _stops()
    for batch in range(0, len(kinds), 6):
        procs, exes, sigs = [], [], []
        for j, kind in enumerate(kinds[batch:batch + 6]):
            out = tmp_path / f'{kind}_{batch + j}'
            if kind == 'dob_controller':
                procs.append(NodeProcess('dob_controller',
                                         params=dict(reference_timeout_s=0.0)))
            elif kind == 'ident_multisine':
                procs.append(NodeProcess('identification', params=dict(
                    output_dir=str(out), emulator_node='/no_emulator_here', **SMALL)))
            else:
                procs.append(NodeProcess('identification', params=dict(
                    experiment='step', output_dir=str(out),
                    controller_node='/no_controller_here', duration_s=3.0,
                    step_time_s=1.0)))
            exes.append(procs[-1].cmd[0].rsplit('/', 1)[-1])
            sigs.append(_signal_for(batch + j))
        results = _stop_at_random(procs, 0.0, 2.5, sigs)
        for r, exe in zip(results, exes):
            _check([r], exe)
    for d in tmp_path.iterdir():
        _check_recordings(d)
    assert _stops() - before == len(kinds)


def test_emulator_idle_lockstep_and_real_time():
    """
    The emulator's own thread stops cleanly with the node.

    Lockstep: waiting on its command subscription; real time: taking commands every period.
    """
    before = _stops()
    for _ in range(ROUNDS):
        modes = [(lock, sig) for lock in (True, False) for sig in (signal.SIGINT, signal.SIGTERM)]
        procs = [NodeProcess('robot_emulator', params=dict(lockstep=lock, preset='linear'))
                 for lock, _ in modes]
        _check(_stop_at_random(procs, 0.0, 2.0, [sig for _, sig in modes]), 'robot_emulator')
    assert _stops() - before == 4 * ROUNDS


def test_closed_loop_mid_run(probe):
    """
    The controller drives the lockstep emulator (no reference needed).

    It is stopped mid-run and restarted; at the end the emulator is stopped while the controller
    drives it.
    """
    from geometry_msgs.msg import PoseStamped
    commands = []
    probe.node.create_subscription(PoseStamped, '/robot/pose_command', commands.append, 10)
    emu = NodeProcess('robot_emulator', params=dict(lockstep=True, preset='linear'))
    probe.wait_for_node('/robot_emulator', 60)
    params = dict(require_reference=False, reference_timeout_s=0.0)

    def commanding(ctrl):
        """
        Wait until this controller is up and commands.

        Older commands still queued for the probe do not count.
        """
        probe.spin_until(lambda: 'controller up' in ctrl.log() or not ctrl.alive(), 60,
                         'the controller up')
        for _ in range(10):
            probe.spin_once(0.01)
        n0 = len(commands)
        probe.spin_until(lambda: len(commands) > n0 + 5 or not ctrl.alive(), 60,
                         'the controller commanding the robot')

    before = _stops()
    for i in range(2 * ROUNDS):                # stopped by SIGINT, restarted, by SIGTERM
        ctrl = NodeProcess('dob_controller', params=params)
        commanding(ctrl)
        _check(_stop_at_random([ctrl], 0.0, 1.0, [_signal_for(i)]), 'dob_controller')
    ctrl = NodeProcess('dob_controller', params=params)
    commanding(ctrl)
    _check(_stop_at_random([emu], 0.0, 1.0, [signal.SIGINT]), 'robot_emulator')
    _check(_stop_at_random([ctrl], 0.0, 0.5, [signal.SIGINT]), 'dob_controller')
    assert _stops() - before == 2 * ROUNDS + 2


def test_identification_while_recording(tmp_path):
    """
    A multisine run and a step-mode recorder, stopped at random moments, finalise their files.

    The multisine run is against the lockstep emulator; beside it the step-mode recorder (no
    controller to wait for: it records the same topics). Both are stopped at random moments after
    their recordings exist; every file is finalised and decodes.
    """
    emu = NodeProcess('robot_emulator', params=dict(lockstep=True, preset='linear'))
    files = 0
    for i in range(2 * ROUNDS):            # the multisine run by SIGINT, then by SIGTERM
        out = tmp_path / f'run{i}'
        ms = NodeProcess('identification', params=dict(output_dir=str(out / 'ms'), **LONG))
        st = NodeProcess('identification', params=dict(
            experiment='step', output_dir=str(out / 'st'), controller_node="''",
            duration_s=1000.0, step_time_s=500.0))
        for p, d in ((ms, out / 'ms'), (st, out / 'st')):
            deadline = time.monotonic() + 90
            while not list(d.glob('*.mcap')) and time.monotonic() < deadline:
                assert p.alive(), p.log()[-3000:]
                time.sleep(0.02)
        results = _stop_at_random([ms, st], 0.0, 1.5, [_signal_for(i), signal.SIGINT])
        _check(results, 'identification')
        for p, _, _ in results:
            assert 'finalised' in p.log(), p.log()[-2000:]
        files += _check_recordings(out / 'ms') + _check_recordings(out / 'st')
    assert files == 4 * ROUNDS
    assert emu.alive()


def _mask(pid: int, field: str) -> int:
    """Return the signal set ``field`` (SigBlk, SigCgt) of /proc/PID/status (0: gone)."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith(field + ':'):
                return int(line.split()[1], 16)
    except OSError:
        pass
    return 0


@pytest.mark.parametrize('exe', ['identification', 'robot_emulator', 'dob_controller'])
def test_a_signal_during_start_up_ends_the_node_quietly(exe):
    """
    SIGINT (and a SIGTERM) at moments from 0 to the installing of the node's handlers.

    Each ends the node with 130 (143) and nothing on its output: no "Fatal Python error:
    init_import_site" (a Ctrl-C during the site import, where the venv's rclpy wheels
    re-execute Python, was exit 1), no KeyboardInterrupt traceback from an import. The moments
    are fractions of how long one start took here (nothing is asserted about time); most of
    them must fall before the handlers are in, or the test would test nothing. A SIGINT that
    finds the process with SIGINT neither blocked nor caught (env(1) before it blocks the two,
    well under a millisecond of its start) ends it by the signal (a shell's 130), with no
    output: accepted there only. Python's own handler (a caught, unblocked SIGINT before the
    node's) is where the fatal error and the tracebacks came from.
    """
    probe = NodeProcess(exe)
    t0 = time.monotonic()
    assert probe.wait_until_catching(), probe.log()[-2000:]
    ready = time.monotonic() - t0
    assert probe.stop(60.0) == 130, probe.log()[-2000:]
    fractions = [RNG.uniform(0.05, 0.9) for _ in range(3 * ROUNDS - 1)]
    moments = [0.0, 0.002] + [ready * f for f in sorted(fractions)]
    early, bit = 0, 1 << (signal.SIGINT - 1)
    for i, delay in enumerate(moments):
        sig = signal.SIGTERM if i == 3 else signal.SIGINT
        p = NodeProcess(exe)
        time.sleep(delay)
        early += signal.SIGTERM not in p.caught_signals()
        pre_python = not (_mask(p.pid, 'SigBlk') | _mask(p.pid, 'SigCgt')) & bit
        p.proc.send_signal(sig)
        try:
            code = p.proc.wait(60.0)
        except subprocess.TimeoutExpired:
            code = p.stop(10.0)
        log = p.log()
        TALLY[(f'{exe} at start-up', code)] += 1
        what = f'{exe}: {sig.name} {delay * 1e3:.0f} ms after its start (of {ready:.2f} s)'
        if pre_python and code == -signal.SIGINT:
            assert log == '', f'{what}: killed by the signal, with output:\n{log[-3000:]}'
            continue
        assert code == EXPECTED[sig], f'{what}: exit {code}:\n{log[-3000:]}'
        assert 'Fatal Python error' not in log and 'Traceback' not in log, f'{what}:\n{log}'
    assert early >= len(moments) // 2, f'{exe}: only {early} of {len(moments)} moments early'
