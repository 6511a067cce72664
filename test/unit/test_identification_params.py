"""
The identification node's parameter table and its checks, without ROS.

The rows are today's parameters (names, defaults, units, ranges, all read-only), and
`identification_params.validate` refuses what the node refuses before it waits for a robot,
with the value in the reason.
"""
import pytest

from dob_control.common.parameter_table import ParameterError
from dob_control.experiments.identification_params import TABLE, design, validate


def test_rows_defaults_units_and_ranges():
    d = TABLE.defaults()
    assert d['experiment'] == 'multisine' and d['poses'] == ['1', '2', '3', '4', '5', '6']
    assert d['axes'] == [True, True, True] and d['step_velocity'] == 0.0393
    assert TABLE['repetitions'].type == 'int' and TABLE['repetitions'].bounds == (1, 1000)
    assert TABLE['wait_timeout_s'].type == 'double' and TABLE['wait_timeout_s'].unit == 's'
    assert TABLE['rate_hz'].bounds == (1.0, 10000.0)
    assert TABLE.read_only_names() == frozenset(TABLE.names)
    assert len(TABLE.names) == 31
    rows = {r[0]: r for r in TABLE.help_rows()}
    assert rows['repetitions'][4] == '1 .. 1000' and rows['repetitions'][5] is True


def test_defaults_validate_and_give_what_the_node_records(tmp_path):
    v = validate({'output_dir': str(tmp_path)})
    assert v['axes'] == ('x', 'y', 'z') and v['step_axis'] == 'x'
    assert list(v)[:2] == ['experiment', 'output_dir'] and list(v)[-1] == 'step_axis'
    assert design(v, 500.0).period_samples == 1000


def test_poses_given_as_numbers_become_their_names(tmp_path):
    v = validate({'output_dir': str(tmp_path), 'poses': [1, 4]})
    assert v['poses'] == ['1', '4']
    assert validate({'output_dir': str(tmp_path), 'poses': 2})['poses'] == ['2']


@pytest.mark.parametrize('values,words', [
    (dict(experiment='sweep'), "experiment = 'sweep': unknown; allowed one of multisine, step"),
    (dict(repetitions=0), 'repetitions = 0: out of range; allowed 1 .. 1000'),
    (dict(poses=['9']), "bad identification parameters: unknown pose '9'"),
    (dict(axes=[True, False]), 'must be 3 booleans for x, y, z'),
    (dict(axes=[False, False, False]), 'axes []: each must be one of x, y, z'),
    (dict(step_direction=[1.0, 1.0, 0.0]), 'step_direction [1.0, 1.0, 0.0]: must be'),
    (dict(experiment='step', duration_s=1.0, step_time_s=2.0),
     'need duration_s > step_time_s >= 0, got 1.0 and 2.0'),
    (dict(output_dir=''), "output_dir '': an empty path"),
    (dict(file_prefix='a/b'), "file_prefix 'a/b': a file name prefix, without '/'"),
    (dict(f_min_hz=60.0, f_max_hz=50.0), 'bad identification parameters: need 0 < f_min_hz'),
    (dict(amplitude_kind='force'), "amplitude_kind = 'force': unknown"),
])
def test_refusals_name_the_value(tmp_path, values, words):
    values = dict(dict(output_dir=str(tmp_path)), **values)
    with pytest.raises(ParameterError) as err:
        validate(values)
    assert words in str(err.value)


def test_a_step_run_does_not_check_the_multisine_settings(tmp_path):
    v = validate(dict(output_dir=str(tmp_path), experiment='step', poses=['9'],
                      f_min_hz=60.0, f_max_hz=50.0))
    assert v['experiment'] == 'step'
