"""
Bad input to the executables, end to end: one refusal per executable.

Exit status 2, exactly one line on stderr, nothing written, and for the nodes before any waiting
(no robot runs on the domain here, so a node that waited for one would sit out its 30 s
wait_timeout_s and then exit 1 naming the robot: the exit code and the line tell, not the time).
The wording of every refusal is checked in-process against the functions these executables
run (test/unit/test_refusals.py); here each executable shows that such a line is what it
prints, that it exits with 2 and that it writes nothing: the emulator and the identification
node and the controller with a refusal of their constructor (after rclpy started; the
controller's is test/unit/test_loop_margin.py's loop-margin refusal), dob-analyze with one
of a verb.
The subprocess time-out only ends a hang: a refusal can take tens of seconds on a loaded machine
(one took more than 25 s beside a second suite and a pip install: the executable's imports).
"""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from ros_harness import executable_path

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / 'README.md'


def _run(exe, *args, cwd, timeout=180.0):
    proc = subprocess.run([str(executable_path(exe)), *args], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, stdin=subprocess.DEVNULL,
                          env=dict(os.environ, RCUTILS_LOGGING_BUFFERED_STREAM='0'))
    return proc.returncode, proc.stdout, proc.stderr


def _files(directory: Path) -> set:
    return {p.relative_to(directory) for p in directory.rglob('*')}


CASES = [
    # (executable, arguments, how the one line starts, words in it)
    ('robot_emulator', ['--ros-args', '-p', 'pose:=pose9'],
     'robot_emulator: error: invalid parameters: ', "unknown pose 'pose9'"),
    ('dob_controller', ['--ros-args', '--params-file', str(ROOT / 'config' / 'dob_proposed.yaml'),
                        '-p', 'q_cutoff_hz:=249.9'],
     'dob_controller: error: invalid start-up parameters: ', 'q_cutoff_hz = 249.9 Hz'),
    ('identification', ['--ros-args', '-p', 'experiment:=step', '-p', 'duration_s:=1.0',
                        '-p', 'step_time_s:=2.0', '-p', 'output_dir:=out'],
     'identification: error: ', 'need duration_s > step_time_s'),
    ('dob-analyze', ['identify', str(README), '--out', 'out'],
     'dob-analyze identify: error: ', 'not an MCAP file'),
]


@pytest.mark.parametrize('exe,args,start,words', CASES, ids=[c[0] for c in CASES])
def test_executable_refuses_in_one_line(tmp_path, exe, args, start, words):
    before = _files(tmp_path)
    code, out, err = _run(exe, *args, cwd=tmp_path)
    lines = err.splitlines()
    assert code == 2, (code, err)
    assert len(lines) == 1, err
    assert lines[0].startswith(start) and words in lines[0], lines[0]
    assert out == '', out
    assert 'Traceback' not in err + out
    assert _files(tmp_path) == before
