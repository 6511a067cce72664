"""`python -m dob_control.tuning.delay_check check FILE`: what delay_margin.sh -y accepts."""
import pytest

from dob_control.tuning import delay_check


def test_a_ros2_param_dump_is_accepted(tmp_path):
    dump = tmp_path / 'tuning.yaml'
    dump.write_text('/dob_controller:\n  ros__parameters:\n    use_sim_time: false\n'
                    '    start_type_description_service: true\n    tau_n: 0.05\n'
                    '    q_cutoff_hz: 7.5\n')
    assert delay_check.controller_values(dump) == {'tau_n': 0.05, 'q_cutoff_hz': 7.5}
    assert delay_check.main(['check', str(dump)]) == 0


@pytest.mark.parametrize('text, words', [
    ('a regular file\n', 'not a ROS 2 parameter file'),
    ('foo: [\n', 'cannot read it as YAML'),
    ('/**:\n  ros__parameters:\n    tau_n: -1.0\n', 'tau_n = -1 s: out of range'),
    ('/**:\n  ros__parameters:\n    preset: linear\n', 'unknown parameter(s): preset'),
])
def test_anything_else_is_one_line_and_exit_2(tmp_path, capsys, text, words):
    f = tmp_path / 'p.yaml'
    f.write_text(text)
    assert delay_check.main(['check', str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and '\n' not in err, err
