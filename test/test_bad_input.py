"""
Bad input to the executables.

Exit status 2, exactly one line on stderr, nothing written, and for the nodes before any waiting
(no robot runs on the domain here, so a node that waited for one would sit out its 30 s
wait_timeout_s and then exit 1 naming the robot: the exit code and the line tell, not the time).
The subprocess time-out only ends a hang: a refusal can take tens of seconds on a loaded machine
(one took more than 25 s beside a second suite and a pip install: the executable's imports).
"""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from ros_harness import executable_path

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / 'bags' / 'identification' / 'linear_pose1_x_rep1.mcap'
README = ROOT / 'README.md'


def _run(exe, *args, cwd, timeout=180.0):
    proc = subprocess.run([str(executable_path(exe)), *args], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, stdin=subprocess.DEVNULL,
                          env=dict(os.environ, RCUTILS_LOGGING_BUFFERED_STREAM='0'))
    return proc.returncode, proc.stdout, proc.stderr


def _files(directory: Path) -> set:
    return {p.relative_to(directory) for p in directory.rglob('*')}


@pytest.fixture
def scratch(tmp_path):
    (tmp_path / 'bad.yaml').write_text('foo: [\n')
    (tmp_path / 'a_file').write_text('not a directory\n')
    (tmp_path / 'scalar.yaml').write_text('hi\n')                       # rcl: no parameters
    (tmp_path / 'typo.yaml').write_text('/**:\n  ros_parameters:\n    tau_n: 0.05\n')
    return tmp_path


NODE_CASES = [
    # (executable, arguments, words of the one line)
    *[(exe, ['--ros-args', '--params-file', 'missing.yaml'], 'missing.yaml: no such file')
      for exe in ('robot_emulator', 'dob_controller', 'identification')],
    *[(exe, ['--ros-args', '--params-file', 'bad.yaml'], 'not a ROS 2 parameter file')
      for exe in ('robot_emulator', 'dob_controller', 'identification')],
    ('identification', ['--ros-args', '--params-file', str(README)],
     'not a ROS 2 parameter file'),
    # YAML that rcl reads as no parameters at all (it started on the defaults, silently)
    ('dob_controller', ['--ros-args', '--params-file', 'scalar.yaml'],
     'scalar.yaml is not a ROS 2 parameter file (no <node>: ros__parameters'),
    ('robot_emulator', ['--ros-args', '--params-file', 'typo.yaml'],
     'typo.yaml is not a ROS 2 parameter file'),
    ('dob_controller', ['--ros-args', '-p', 'axes:=[x,y]'], 'parameter axes'),
    ('identification', ['--ros-args', '-p', 'output_dir:='], 'parameter output_dir'),
    ('identification', ['--ros-args', '-p', "output_dir:=''"], 'output_dir'),
    ('identification', ['--ros-args', '-p', 'output_dir:=a_file/sub'], 'a_file is not a '
     'directory'),
    ('identification', ['--ros-args', '-h'], 'unknown ROS argument'),
    # a misspelt -p (rcl would ignore it silently and leave the default in force)
    ('dob_controller', ['--ros-args', '-p', 'max_command_lead:=0.05'],
     "no parameter 'max_command_lead' (did you mean max_command_lead_m?)"),
    ('robot_emulator', ['--ros-args', '-p', 'lockstepp:=true'], 'did you mean lockstep?'),
    ('identification', ['--ros-args', '-p', 'duration:=3.0'], "no parameter 'duration'"),
    ('dob_controller', ['--ros-args', '--bogus'], 'unknown ROS argument'),
    ('identification', ['--ros-args', '-p', 'experiment:=bogus'],
     "experiment = 'bogus': unknown; allowed one of multisine, step"),
    ('identification', ['--ros-args', '-p', 'poses:=[9]'], 'unknown pose'),
    ('identification', ['--ros-args', '-p', "axes:=['q']"], 'axes'),
    ('identification', ['--ros-args', '-p', 'axes:=[true,false]'], '3 booleans for x, y, z'),
    ('identification', ['--ros-args', '-p', 'repetitions:=0'],
     'repetitions: 0 is outside the allowed range 1 .. 1000'),
    ('identification', ['--ros-args', '-p', 'wait_timeout_s:=5'], 'wait_timeout_s'),
    ('identification', ['--ros-args', '-p', 'experiment:=step', '-p',
                        'step_direction:=[1.0,1.0,0.0]'], 'step_direction'),
    ('identification', ['--ros-args', '-p', 'experiment:=step', '-p', 'duration_s:=1.0',
                        '-p', 'step_time_s:=2.0'], 'duration_s > step_time_s'),
    ('identification', ['--no-such-option'], 'unrecognized arguments'),
    # rclpy's own refusals of a start-up value, as one line with the value and the range
    ('dob_controller', ['--ros-args', '-p', 'tau_n:=-1.0'],
     'parameter tau_n: -1.0 is outside the allowed range 0.0 .. 1.0'),
    ('dob_controller', ['--ros-args', '-p', 'tau_n:=-1'],
     'parameter tau_n: -1 is integer, tau_n is double (write -1.0)'),
    ('robot_emulator', ['--ros-args', '-p', 'delay_s:=abc'],
     'parameter delay_s: abc is string, delay_s is double'),
    ('dob_controller', ['--ros-args', '-p', 'nominal_model:=fourth'],
     "error: invalid start-up parameters: nominal_model = 'fourth'"),
    ('robot_emulator', ['--ros-args', '-p', 'pose:=pose9'],
     "error: invalid parameters: unknown pose 'pose9'"),
    # a -p of another type than the parameter file's value: rcl keeps both and rclpy hands the
    # node the file's, in either order; refused as without the file
    *[('dob_controller', args, 'parameter axes: [x] is string_array, axes is bool_array (3 '
       'booleans for x, y, z, e.g. -p axes:=[true,false,false])')
      for args in (['--ros-args', '--params-file', str(ROOT / 'config' / 'dob_proposed.yaml'),
                    '-p', 'axes:=[x]'],
                   ['--ros-args', '-p', 'axes:=[x]', '--params-file',
                    str(ROOT / 'config' / 'dob_proposed.yaml')])],
    ('dob_controller', ['--ros-args', '-p', 'q_cutoff_hz:=abc', '--params-file',
                        str(ROOT / 'config' / 'dob_proposed.yaml')],
     'parameter q_cutoff_hz: abc is string, q_cutoff_hz is double'),
    ('identification', ['--ros-args', '--params-file',
                        str(ROOT / 'config' / 'identification.yaml'), '-p', 'axes:=[x]'],
     'parameter axes: [x] is string_array'),
    ('robot_emulator', ['--ros-args', '--params-file',
                        str(ROOT / 'config' / 'emulator_realistic.yaml'), '-p', 'rate_hz:=abc'],
     'parameter rate_hz: abc is string, rate_hz is double'),
    # the same type as the file's but before it (rcl: the last wins): still checked
    ('dob_controller', ['--ros-args', '-p', 'tau_n:=5.0', '--params-file',
                        str(ROOT / 'config' / 'dob_proposed.yaml')],
     'parameter tau_n: 5.0 is outside the allowed range 0.0 .. 1.0'),
    ('dob_controller', ['--ros-args', '-p', 'axes:=[x,y]'], 'e.g. -p axes:=[true,false,false]'),
    ('dob_controller', ['--check-args', '--ros-args', '-p', 'tau_n:=abc'], 'parameter tau_n'),
]


@pytest.mark.parametrize('exe,args,words', NODE_CASES,
                         ids=[f'{c[0]}:{" ".join(c[1])}' for c in NODE_CASES])
def test_node_refuses_in_one_line(scratch, exe, args, words):
    before = _files(scratch)
    code, out, err = _run(exe, *args, cwd=scratch)
    lines = err.splitlines()
    assert code == 2, (code, err)
    assert len(lines) == 1, err
    assert words in lines[0], lines[0]
    assert 'Traceback' not in err + out
    assert _files(scratch) == before


def _cli_cases(d: Path):
    out = str(d / 'out')
    under_file = str(d / 'a_file' / 'sub')
    return [
        (['identify', str(README), '--out', out], 'not an MCAP file'),
        (['identify', str(d / 'nothing.mcap'), '--out', out], 'no such recording'),
        (['identify', str(BAG), '--out', under_file], 'a_file is not a directory'),
        (['identify', str(BAG), '--out', str(d / 'a_file')], 'not a directory'),
        (['identify', str(BAG), '--out', out, '--kp', '-1'], '--kp must be positive'),
        (['identify', str(BAG), '--out', out, '--fq', '400'], 'Nyquist'),
        (['identify', str(BAG), '--out', out, '--output', 'force'], 'invalid choice'),
        (['identify', '--out', out], 'required'),
        (['identify', str(BAG), str(BAG.with_name('realistic_pose1_x_rep1.mcap')), '--out', out],
         'different emulator presets (linear (linear_pose1_x_rep1.mcap), realistic'),
        (['steps', str(README), '--out', out], 'not an MCAP file'),
        (['steps', str(BAG), '--out', out], 'not a step experiment'),
        (['steps', str(BAG), '--out', under_file], 'a_file is not a directory'),
        (['report', '--out', under_file], 'a_file is not a directory'),
        (['report', '--out', out, '--fq', '0'], '--fq'),
        (['step', '--fq', '-1'], '--fq'),
        (['step', '--models', 'bogus'], 'unknown nominal model'),
        (['step', '--tau-n', 'abc'], 'invalid float value'),
        (['bogus'], 'invalid choice'),
        ([], 'required'),
    ]


@pytest.mark.parametrize('index', range(len(_cli_cases(Path('/x')))))
def test_dob_analyze_refuses_in_one_line(scratch, index):
    args, words = _cli_cases(scratch)[index]
    before = _files(scratch)
    code, out, err = _run('dob-analyze', *args, cwd=scratch, timeout=120.0)
    lines = err.splitlines()
    assert code == 2, (args, code, err)
    assert len(lines) == 1, (args, err)
    assert words in lines[0], (args, lines[0])
    assert out == ''
    assert _files(scratch) == before, args


def test_unknown_names_in_a_parameter_file_are_named_not_refused(tmp_path):
    """A file may be shared between nodes: its unknown keys are one warning line each."""
    from dob_control.ros.command_line import unknown_parameter_problem
    f = tmp_path / 'p.yaml'
    f.write_text('/**:\n  ros__parameters:\n    tau_nn: 0.1\n    tau_n: 0.05\n'
                 'other_node:\n  ros__parameters:\n    anything: 1\n'
                 '/**/dob_controller:\n  ros__parameters:\n    q_cutof_hz: 7.5\n')
    argv = ['dob_controller', '--ros-args', '--params-file', str(f), '-p', 'tau_n:=0.02']
    problem, warnings = unknown_parameter_problem(argv, 'dob_controller',
                                                  ['tau_n', 'q_cutoff_hz'])
    assert problem is None
    assert len(warnings) == 2 and 'tau_nn' in warnings[0] and 'did you mean tau_n' in warnings[0]
    assert 'q_cutof_hz' in warnings[1] and 'anything' not in ' '.join(warnings)
