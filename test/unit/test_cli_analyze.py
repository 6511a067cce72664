"""`dob-analyze step` and `dob-analyze report`: output contract and refusals."""
import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from dob_control.cli.main import main
from dob_control.control.closed_loop import step_response
from dob_control.control.nominal_models import MODEL_NAMES, QFilter
from dob_control.control.plant import RobotPlant
from dob_control.control.step_metrics import METRIC_KEYS, step_metrics
from dob_control.control.step_prediction import PAPER_FQ_HZ


def run(capsys, *argv):
    """In-process run: (exit status, stdout, stderr); argparse errors exit via SystemExit."""
    try:
        status = main(list(argv))
    except SystemExit as exc:
        status = exc.code
    out, err = capsys.readouterr()
    return status, out, err


@pytest.fixture(scope='module')
def table_15():
    exe = shutil.which('dob-analyze')
    cmd = [exe] if exe else [sys.executable, '-m', 'dob_control.cli.main']
    proc = subprocess.run(cmd + ['predict', '--fq', '15', '--tau-n', '0.0265', '--json'],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_step_json_is_one_object_with_the_contract_keys(table_15):
    table = json.loads(table_15)                 # exactly one JSON document
    assert table_15.strip().count('\n') == 0
    assert list(table) == list(MODEL_NAMES)
    for name, row in table.items():
        assert list(row) == list(METRIC_KEYS), name
        assert 0 < row['rise_time'] < row['settling_time'] < 2.0
        assert row['peak'] == pytest.approx(1 + row['overshoot_pct'] / 100, rel=1e-9)
        assert 0 < row['peak_time'] < row['settling_time'] + 0.2


def test_step_json_matches_a_direct_computation(table_15):
    """The verb prints what the simulation and the metrics give for a long fixed horizon."""
    table = json.loads(table_15)
    from dob_control.control.step_prediction import AnalysisSetup
    setup = AnalysisSetup(tau_n=0.0265)
    for name in MODEL_NAMES:
        resp = step_response(RobotPlant(), setup.model(name), QFilter(15.0), t_end=3.0)
        ref = step_metrics(resp.t, resp.v, final_value=1.0)
        for key in METRIC_KEYS:
            assert table[name][key] == pytest.approx(ref[key], rel=1e-6, abs=1e-9), (name, key)


def test_none_row_is_r_delayed_and_independent_of_fq(capsys):
    status, out, _ = run(capsys, 'predict', '--fq', '5', '--json', '--models', 'none')
    assert status == 0
    row5 = json.loads(out)['none']
    status, out, _ = run(capsys, 'predict', '--fq', '30', '--json', '--models', 'none')
    assert json.loads(out)['none'] == row5
    from scipy import signal
    t = np.linspace(0, 2, 200001)
    _, y = signal.step(signal.lti(*RobotPlant().inner_loop()), T=t)
    ref = step_metrics(t + 0.003, y, final_value=1.0)
    assert row5['rise_time'] == pytest.approx(ref['rise_time'], abs=1e-6)
    assert row5['peak_time'] == pytest.approx(ref['peak_time'], abs=2e-5)
    assert row5['overshoot_pct'] == pytest.approx(ref['overshoot_pct'], abs=1e-4)


def test_step_human_table(capsys):
    status, out, err = run(capsys, 'predict', '--fq', '30', '--tau-n', '0.0265')
    assert status == 0 and err == ''
    lines = out.splitlines()
    for name in MODEL_NAMES:
        assert any(line.startswith(name) for line in lines), name
    assert 'fQ = 30 Hz' in lines[0]
    # proposed at 30 Hz never exceeds its final value: no peak time
    proposed = next(line for line in lines if line.startswith('proposed')).split()
    assert proposed[3] == '0.00' and proposed[-1] == '-'


def test_peak_of_monotone_response_is_null_in_json(capsys):
    status, out, _ = run(capsys, 'predict', '--fq', '30', '--json', '--models', 'proposed')
    assert status == 0
    row = json.loads(out)['proposed']
    assert row['peak_time'] is None and row['overshoot_pct'] == 0.0 and row['peak'] == 1.0


@pytest.mark.parametrize('argv, needle', [
    (['--fq', '-1'], '--fq'),
    (['--fq', '0'], '--fq'),
    (['--fq', '250'], 'Nyquist'),
    (['--fq', '100'], 'unstable'),
    (['--tau-n', '0'], '--tau-n'),
    (['--tau-n', '-0.02'], '--tau-n'),
    (['--models', 'none,bogus'], 'bogus'),
    (['--kin', '0'], '--kin'),
    (['--delay', '0'], '--delay'),
    (['--fq', 'fast'], '--fq'),
    (['--fq', 'nan'], '--fq'),
])
def test_step_bad_arguments_one_line_nonzero_nothing_printed(capsys, argv, needle):
    status, out, err = run(capsys, 'predict', *argv)
    assert status != 0
    assert out == ''
    assert len(err.strip().splitlines()) == 1, err
    assert needle in err


def test_report_writes_pngs_and_summary(tmp_path, capsys):
    out_dir = tmp_path / 'report'
    status, out, err = run(capsys, 'report', '--out', str(out_dir), '--fq', '5', '15')
    assert status == 0, err
    pngs = sorted(p.name for p in out_dir.glob('*.png'))
    assert pngs == ['bode_nominal_models.png', 'small_gain.png', 'step_responses.png']
    for name in pngs:
        data = (out_dir / name).read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 20_000, name
    md = (out_dir / 'summary.md').read_text()
    for name in pngs:
        assert f']({name})' in md
    assert '### fQ = 5 Hz' in md and '### fQ = 15 Hz' in md
    assert md.count('| proposed |') >= 2
    assert 'margin' in md
    assert 'report:' in err                      # progress on stderr
    assert str(out_dir / 'summary.md') in out


@pytest.mark.parametrize('argv', [
    ['--fq', '-3'], ['--tau-n', '0'], ['--fq', '1', '300'], ['--sg-tau-n', '-1'],
    ['--sg-fq', '0'],
])
def test_report_bad_arguments_write_nothing(tmp_path, capsys, argv):
    out_dir = tmp_path / 'nothing' / 'here'
    status, out, err = run(capsys, 'report', '--out', str(out_dir), *argv)
    assert status != 0
    assert len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / 'nothing').exists()


def test_report_refuses_a_file_as_out_dir(tmp_path, capsys):
    target = tmp_path / 'file.txt'
    target.write_text('keep me')
    status, _, err = run(capsys, 'report', '--out', str(target))
    assert status != 0 and 'not a directory' in err
    assert target.read_text() == 'keep me'


def test_step_out_writes_the_figure_and_the_table_with_its_definitions(tmp_path, capsys):
    out_dir = tmp_path / 'step'
    status, out, err = run(capsys, 'predict', '--fq', '15', '--out', str(out_dir))
    assert status == 0, err
    md = (out_dir / 'step.md').read_text()
    assert '| proposed |' in md and 'first peak' in md and '"-"' in md
    assert (out_dir / 'step_responses.png').read_bytes()[:4] == b'\x89PNG'
    target = tmp_path / 'file.txt'
    target.write_text('keep me')
    status, out, err = run(capsys, 'predict', '--out', str(target))
    assert status == 2 and out == '' and len(err.strip().splitlines()) == 1
    assert target.read_text() == 'keep me'


def test_identify_refuses_an_unknown_reference_pose_before_any_work(tmp_path, capsys):
    from pathlib import Path
    bag = Path(__file__).resolve().parents[2] / 'bags' / 'identification' / \
        'linear_pose1_x_rep1.mcap'
    status, out, err = run(capsys, 'identify', str(bag), '--out', str(tmp_path / 'o'),
                           '--reference-pose', 'pose9')
    assert status == 2 and out == ''
    assert len(err.strip().splitlines()) == 1 and 'pose9' in err and 'pose1' in err
    assert not (tmp_path / 'o').exists()


def test_paper_cutoffs():
    assert PAPER_FQ_HZ == (1.0, 5.0, 15.0, 30.0)


def _synthetic_step_recording(path, duration_s=4.0, step_time_s=1.0, vr=0.0393, rate=500.0):
    """
    Write a step-mode recording as the identification node writes it, in many small chunks.

    The response is first order.
    """
    from geometry_msgs.msg import TwistStamped

    from dob_control.recording.writer import Recorder
    meta = dict(experiment='step', step_axis='x', step_velocity=vr, step_time_s=step_time_s,
                duration_s=duration_s, controller_parameters=dict(nominal_model='proposed',
                                                                  tau_n=0.05, q_cutoff_hz=7.5))
    with Recorder(path, chunk_size=4096, flush_interval_s=0, metadata=meta) as rec:
        for k in range(int(duration_s * rate) + 1):
            t_ns = int(round(k * 1e9 / rate))
            t = t_ns * 1e-9
            msg = TwistStamped()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
            msg.twist.linear.x = vr * (1 - np.exp(-(t - step_time_s) / 0.03)) \
                if t >= step_time_s else 0.0
            rec.write('/robot/velocity', msg, t_ns)
            ref = TwistStamped()
            ref.header.stamp = msg.header.stamp
            ref.twist.linear.x = vr if t >= step_time_s else 0.0
            rec.write('/dob_controller/command_velocity', ref, t_ns)


@pytest.mark.parametrize('fraction', [0.8, 0.9, 0.95, 0.97])
def test_steps_reads_a_truncated_recording_and_says_so_once(tmp_path, capsys, fraction):
    whole = tmp_path / 'step_slow_proposed.mcap'
    _synthetic_step_recording(whole)
    cut = tmp_path / 'cut' / 'step_slow_proposed.mcap'
    cut.parent.mkdir()
    data = whole.read_bytes()
    cut.write_bytes(data[:int(len(data) * fraction)])  # a recorder killed late in the run
    status, out, err = run(capsys, 'steps', str(cut), '--out', str(tmp_path / 'a'),
                           '--no-plots', '--json')
    assert status == 0, err
    lines = err.splitlines()
    assert len(lines) == 1 and 'truncated' in lines[0] and str(cut) in lines[0], err
    row = json.loads(out)['runs'][0]
    assert row['truncated'] is True
    full = run(capsys, 'steps', str(whole), '--out', str(tmp_path / 'b'), '--no-plots',
               '--json')
    assert full[0] == 0 and full[2] == ''
    assert json.loads(full[1])['runs'][0]['truncated'] is False


def test_step_is_the_hidden_former_name_of_predict(capsys):
    """Scripts written for ``dob-analyze step`` keep working; ``--help`` lists ``predict`` only."""
    assert run(capsys, 'step', '--fq', '5', '--json', '--models', 'none')[1] == \
        run(capsys, 'predict', '--fq', '5', '--json', '--models', 'none')[1]
    listing = run(capsys, '--help')[1].splitlines()
    verbs = [ln.split()[0] for ln in listing if ln[:4] == '    ' and ln[4:5].strip()]
    assert 'predict' in verbs and 'steps' in verbs and 'step' not in verbs, listing


BAGS = __import__('pathlib').Path(__file__).resolve().parents[2] / 'bags' / 'identification'
NOT_CREATABLE = '/proc/dob_control_nope'
"""A directory no process may make, root included (os.access alone says /proc is writable)."""


@pytest.mark.skipif(not __import__('os').path.isdir('/proc/self'), reason='needs Linux /proc')
@pytest.mark.parametrize('argv', [
    ['identify', str(BAGS / 'linear_pose1_x_rep1.mcap')],
    ['tune', str(BAGS / 'linear_pose1_x_rep1.mcap'), str(BAGS / 'linear_pose2_x_rep1.mcap')],
    ['report'], ['predict', '--fq', '15'], ['steps', str(BAGS / 'linear_pose1_x_rep1.mcap')],
])
def test_every_writing_verb_refuses_an_out_that_cannot_be_made_before_any_work(capsys, argv):
    status, out, err = run(capsys, *argv, '--out', NOT_CREATABLE)
    assert status == 2 and out == '', (status, out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and NOT_CREATABLE in lines[0] and 'Traceback' not in err, err
    assert 'cannot be created' in lines[0], err      # before any reading: no progress line


def test_identify_without_reference_pose_follows_a_recording_without_pose1(tmp_path, capsys):
    status, out, err = run(capsys, 'identify', str(BAGS / 'linear_pose2_x_rep1.mcap'),
                           '--out', str(tmp_path / 'o'), '--json', '--quiet')
    assert status == 0, err
    assert '--reference-pose' not in err
    assert json.loads(out)['fit_of'].startswith('pose2'), out[:200]


def test_steps_refuses_a_recording_given_twice_by_any_spelling(tmp_path, capsys):
    bag = tmp_path / 'step_slow_proposed.mcap'
    _synthetic_step_recording(bag, duration_s=2.0)
    (tmp_path / 'sub').mkdir()
    for second in (str(bag), str(tmp_path / 'sub' / '..' / bag.name)):
        status, out, err = run(capsys, 'steps', str(bag), second, '--out',
                               str(tmp_path / 'a'), '--no-plots')
        assert status == 2 and out == '', err
        assert len(err.strip().splitlines()) == 1 and 'twice' in err and second in err, err
        assert not (tmp_path / 'a').exists()


def test_identify_refuses_a_recording_named_twice_through_its_directory(tmp_path, capsys):
    status, out, err = run(capsys, 'identify', str(BAGS), str(BAGS / 'linear_pose3_x_rep1.mcap'),
                           '--out', str(tmp_path / 'o'))
    assert status == 2 and out == '', err
    assert len(err.strip().splitlines()) == 1 and 'twice' in err, err
    assert not (tmp_path / 'o').exists()


def test_python_m_refuses_in_one_line_as_the_installed_command(tmp_path):
    """``python -m dob_control.cli.main``: the verbs' CliError is not the __main__ module's."""
    proc = subprocess.run([sys.executable, '-m', 'dob_control.cli.main', 'report', '--out',
                           str(tmp_path / 'f' / 'x'), '--fq', '0'], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 2 and 'Traceback' not in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and '--fq' in proc.stderr, proc.stderr
