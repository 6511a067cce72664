"""
`dob-analyze identify` on the example recordings in bags/identification.

The recordings are made by scripts/record_identification.sh from the emulator. Checked: the fit,
the small-gain claims, the CLI contract, and that an independent reader decodes every message of
every bag. The CLI runs in-process (`analyze.run`).
"""
import json
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

import analyze

BAGS = Path(__file__).resolve().parents[2] / 'bags' / 'identification'
LINEAR = sorted(BAGS.glob('linear_pose*_x_rep1.mcap'))


def _truth(js, stderr, bag, axis='x'):
    """
    Return the figures the emulator had and ``fitted/true - 1`` of the main fit.

    ``--truth`` reads them from the recordings' metadata (the emulator's reported
    ``linear_model_<axis>``); they must equal what robot_emulator itself computes from the
    recorded parameters (a test may import it; dob_control may not).
    """
    assert 'truth' in js, stderr[-2000:]
    from dob_control.recording.reader import read_experiment
    from robot_emulator.emulator import Config, Emulator
    params = read_experiment(bag)['emulator_parameters']
    rebuilt = Emulator(Config.from_parameters(params)).linear_axis_figures()[axis]
    for k, v in rebuilt.items():
        assert js['truth'][k] == pytest.approx(v, rel=1e-12), (k, js['truth'][k], v)
    return js['truth'], js['fit_error']


@pytest.fixture(scope='module')
def linear_result(tmp_path_factory):
    out = tmp_path_factory.mktemp('identify')
    proc = analyze.run('identify', *LINEAR, '--out', out, '--json', '--truth')
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout), out, proc.stderr


def test_example_bags_exist_and_are_small():
    assert len(LINEAR) == 6
    total = sum(p.stat().st_size for p in BAGS.glob('*.mcap'))
    assert total < 8e6


@pytest.mark.parametrize('path', sorted(BAGS.glob('*.mcap')), ids=lambda p: p.name)
def test_every_message_of_every_bag_decodes_with_mcap_ros2_support(path):
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        n = sum(1 for m in reader.iter_decoded_messages() if m.decoded_message is not None)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert n == summary.statistics.message_count > 10000
    topics = {c.topic for c in summary.channels.values()}
    assert {'/robot/pose_command', '/robot/pose', '/robot/velocity', '/robot/joint_states',
            '/diagnostics', '/identification/events'} <= topics
    assert json.loads(meta['experiment']['emulator_parameters'])['lockstep'] is True


def test_linear_pose1_fit_within_2_percent_of_the_emulator_figures(linear_result):
    js, out, _ = linear_result
    assert js['fit_of'] == 'pose1 x'
    assert set(js['fit']) == {'kp', 'ki', 'delay_s', 'M1', 'B1', 'M2', 'B2', 'k', 'Mrn',
                              'Brn', 'tau_n'}
    assert js['fit']['kp'] == 2000.0 and js['fit']['ki'] == 40000.0
    _, fit_error = _truth(js, linear_result[2], LINEAR[0])
    for name, err in fit_error.items():
        assert abs(err) < 0.02, (name, err)
    assert js['fit']['tau_n'] == pytest.approx(js['fit']['Brn'] / 40000.0)


def test_small_gain_of_the_proposed_model_holds_across_the_six_poses(linear_result):
    js, out, _ = linear_result
    sg = js['small_gain']
    assert sg['fq_hz'] == 15.0 and sg['tau_n'] == 0.01875   # Brn/kin (the paper prints 0.0187)
    checked = 0
    for pose, axes in sg['results'].items():
        if pose == 'pose1':
            continue
        prop = axes['x']['proposed']['spec']
        assert prop['holds'], (pose, prop)
        assert axes['x']['full']['spec'] is not None
        checked += 1
    assert checked == 5
    summary = (out / 'identify_summary.md').read_text()
    assert '## Small gain' in summary and 'proposed' in summary
    for key in ('frf_x', 'small_gain_x'):
        assert Path(js['plots'][key]).stat().st_size > 10000


def test_progress_goes_to_stderr(linear_result):
    _, _, stderr = linear_result
    assert 'reading 1/6' in stderr and 'fitting 6/6' in stderr


@pytest.mark.parametrize('args,words', [
    (['nonexistent.mcap', '--out', '/tmp/x'], 'no such recording'),
    ([str(LINEAR[0]), '--out', '/tmp/x', '--fq', '-3'], '--fq must be positive'),
])
def test_bad_arguments_exit_non_zero_with_one_line(args, words):
    proc = analyze.run('identify', *args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], proc.stderr


REALISTIC = sorted(BAGS.glob('realistic_pose1_x_rep*.mcap'))


def test_realistic_pose1_fit_within_10_percent_of_the_emulator_figures(tmp_path):
    """
    config/identification_realistic.yaml against the realistic emulator at pose 1.

    The experiment is a multisine on a drift that keeps the joints sliding, alternating direction.
    Every figure the data determine (standard error <= 10 %) is within 10 % of what the emulator
    really has there (B1 with its joint viscous friction); a figure they do not determine (standard
    error > 10 %: B1, the least determined by far) within two of its standard errors, and named as
    poorly determined in the summary.

    At the pose 1 chosen for room to move (near and high) the x motion turns joint 3 at
    0.062 rad/s instead of 0.098, so friction is less linear at the multisine troughs and B1
    reads about -20 % with a 30 % standard error; the other figures stay within 2.3 %.
    """
    assert len(REALISTIC) >= 2
    proc = analyze.run('identify', *REALISTIC, '--out', tmp_path, '--json', '--truth',
                       '--quiet')
    assert proc.returncode == 0, proc.stderr[-2000:]
    js = json.loads(proc.stdout)
    truth, err = _truth(js, proc.stderr, REALISTIC[0])
    fit, se = js['fit'], js['fit_std']
    assert set(err) == {'delay_s', 'M1', 'B1', 'M2', 'B2', 'k'}
    assert truth['B1'] > 1.2 * 222.42      # the viscous friction is in the truth
    rel_se = {k: se[k] / fit[k] for k in err}
    assert max(rel_se, key=rel_se.get) == 'B1', rel_se
    determined = {k: e for k, e in err.items() if rel_se[k] <= 0.10}
    assert set(determined) >= {'delay_s', 'M1', 'M2', 'k'}, rel_se
    assert max(abs(e) for e in determined.values()) < 0.10, err
    for k in set(err) - set(determined):
        assert abs(err[k]) < 2 * rel_se[k], (k, err[k], rel_se[k])
    summary = (tmp_path / 'identify_summary.md').read_text()
    assert 'standard error' in summary
    assert 'really had' in summary
    assert 'Poorly determined by these data' in summary and 'pose1 x B1' in summary


def test_truth_is_read_from_the_recorded_metadata_not_rebuilt():
    """`recorded_truth` on synthetic metadata: the emulator's linear model, or one clear reason."""
    from dob_control.identification.truth import NoRecordedTruth, recorded_truth
    params = {'delay_s': 0.003, 'linear_model_x': [88.9, 300.4, 22.2, 722.5, 2.2e5],
              'linear_model_y': [1.0, 2.0, 3.0, 4.0, 5.0]}
    assert recorded_truth({'emulator_parameters': params}, 'x') == {
        'delay_s': 0.003, 'M1': 88.9, 'B1': 300.4, 'M2': 22.2, 'B2': 722.5, 'k': 2.2e5}
    assert recorded_truth({'emulator_parameters': params}, 'y')['k'] == 5.0
    assert recorded_truth({'emulator_parameters': {}}, 'x') is None     # not the emulator
    assert recorded_truth({}, 'x') is None
    old = 'no linear_model_z .*recorded before the emulator stated its linear model'
    with pytest.raises(NoRecordedTruth, match=old):
        recorded_truth({'emulator_parameters': params}, 'z')
    with pytest.raises(NoRecordedTruth, match='expected'):
        recorded_truth({'emulator_parameters': {'linear_model_x': [1.0, 2.0]}}, 'x')
