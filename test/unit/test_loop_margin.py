"""
The controller refuses a setting whose DOB loop would ring (`controller_params.check_loop_margin`).

ROS-free: the signed gain margin of `sampled_loop.gain_margin_db` against the spectral radius
of the robot scaled another way (its numerator, through `sample_plant`), the refusal's
wording (also of a refused start-up), `min_gain_margin_db`, and the shipped settings. Over
DDS (test/integration/test_loop_margin_node.py): a live ``ros2 param set`` is refused and
changes nothing.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from dob_control.common.parameter_table import ParameterError
from dob_control.control import sampled_loop as sl
from dob_control.control.nominal_models import QFilter
from dob_control.control.plant import RobotPlant
from dob_control.controller.params import DEFAULTS, build_model, loop_margin, validate
from dob_control.tuning.delay_check import controller_values

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = sorted((ROOT / 'config').glob('dob_*.yaml'))


def _values(**change) -> dict:
    v = dict(DEFAULTS, min_gain_margin_db=-40.0)      # past the check: only the margin
    v.update(change)
    return validate(v).values


def _radius_with_gain(v: dict, gain_db: float) -> float:
    """Spectral radius of the loop around ``k R``, ``k`` put into R's numerator."""
    plant = RobotPlant()
    num, den = plant.inner_loop()
    k = 10.0 ** (gain_db / 20.0)
    sp = sl.sample_plant((np.asarray(num) * k, den), v['rate_hz'], plant.delay_s)
    obs = sl.sample_observer(build_model(v['nominal_model'], v), QFilter(v['q_cutoff_hz']),
                             v['rate_hz'])
    return float(sl.spectral_radius(sp, obs))


@pytest.mark.parametrize('change', [
    dict(nominal_model='proposed', tau_n=0.05, q_cutoff_hz=30.0),
    dict(nominal_model='full', q_cutoff_hz=15.0),
    dict(nominal_model='reduced', kpn=100.0, kin=400.0, mrn=2.5, brn=20.0, q_cutoff_hz=60.0),
    dict(nominal_model='proposed', tau_n=0.05, q_cutoff_hz=15.0, rate_hz=250.0),
])
def test_a_stable_loop_rings_where_its_margin_says(change):
    v = _values(**change)
    gm = loop_margin(v)
    assert gm.spectral_radius < 1 and 0 < gm.margin_db < 40 and gm.side == 'up'
    assert _radius_with_gain(v, 0.0) == pytest.approx(gm.spectral_radius, abs=1e-9)
    assert _radius_with_gain(v, gm.margin_db - 0.05) < 1.0
    assert _radius_with_gain(v, gm.margin_db + 0.05) > 1.0


@pytest.mark.parametrize('fq', [60.0, 249.9])
def test_an_unstable_loop_has_a_negative_margin_to_stability(fq):
    v = _values(nominal_model='proposed', tau_n=0.05, q_cutoff_hz=fq)
    gm = loop_margin(v)
    assert gm.spectral_radius > 1 and gm.margin_db < 0 and gm.side == 'down'
    assert _radius_with_gain(v, gm.margin_db - 0.05) < 1.0       # that much lower: stable
    assert _radius_with_gain(v, gm.margin_db + 0.05) > 1.0


def test_without_an_observer_nothing_can_ring():
    gm = loop_margin(_values(nominal_model='none', q_cutoff_hz=249.9))
    assert gm.margin_db == float('inf')
    validate(dict(nominal_model='none', q_cutoff_hz=249.9))


def test_the_issue_setting_is_refused_naming_value_margin_and_allowed():
    """Item 5 of issue 19: q_cutoff_hz 249.9 on dob_proposed.yaml was accepted."""
    cfg = controller_values(ROOT / 'config' / 'dob_proposed.yaml')
    cfg['q_cutoff_hz'] = 249.9
    gm = loop_margin(_values(**cfg))
    with pytest.raises(ParameterError) as err:
        validate(cfg)
    text = str(err.value)
    for words in ("nominal_model 'proposed' (tau_n=0.05)", 'q_cutoff_hz = 249.9 Hz',
                  'rate_hz 500 Hz', 'nominal robot of docs/reference.md §1', 'Td 3 ms',
                  'unstable', f'spectral radius {gm.spectral_radius:.3f}',
                  f'gain margin {gm.margin_db:.1f} dB',
                  'allowed: a gain margin of at least min_gain_margin_db = 6 dB'):
        assert words in text, (words, text)
    assert '\n' not in text


def test_min_gain_margin_db_sets_the_boundary():
    v = _values(nominal_model='proposed', tau_n=0.05, q_cutoff_hz=45.0)
    margin = loop_margin(v).margin_db
    assert 0 < margin < DEFAULTS['min_gain_margin_db']
    with pytest.raises(ParameterError, match=f'gain margin of only {margin:.1f} dB'):
        validate(dict(v, min_gain_margin_db=DEFAULTS['min_gain_margin_db']))
    validate(dict(v, min_gain_margin_db=margin - 0.1))
    with pytest.raises(ParameterError, match='min_gain_margin_db = '):
        validate(dict(v, min_gain_margin_db=margin + 0.1))
    # lowered below zero, a loop that rings on the nominal robot is accepted (experiments)
    validate(dict(v, q_cutoff_hz=249.9, min_gain_margin_db=-40.0))


@pytest.mark.parametrize('change, words', [
    (dict(q_cutoff_hz=100.0), 'q_cutoff_hz = 100 Hz'),               # tau_n 0.01875: 3.5 dB
    (dict(q_cutoff_hz=60.0, tau_n=0.05), "'proposed' (tau_n=0.05)"),  # unstable
    (dict(q_cutoff_hz=60.0, nominal_model='full'), "nominal_model 'full' (full_kp=2000"),
    (dict(q_cutoff_hz=150.0, nominal_model='reduced'), "nominal_model 'reduced' (kpn=2000"),
    (dict(q_cutoff_hz=100.0, rate_hz=250.0, tau_n=0.0265), 'rate_hz 250 Hz'),
])
def test_every_value_of_the_loop_is_checked(change, words):
    base = dict(change)
    base['min_gain_margin_db'] = -40.0
    validate(base)                                  # only the margin refuses it
    assert loop_margin(validate(base).values).margin_db < DEFAULTS['min_gain_margin_db']
    with pytest.raises(ParameterError, match=re.escape(words)):
        validate(change)


@pytest.mark.parametrize('path', CONFIGS, ids=lambda p: p.name)
def test_shipped_configs_keep_the_default_margin(path):
    cfg = validate(controller_values(path))
    assert loop_margin(cfg.values).margin_db >= DEFAULTS['min_gain_margin_db']


def test_readme_settings_pass_the_check():
    """The README's ``ros2 param set`` lines in order, on the file its block starts with."""
    readme = (ROOT / 'README.md').read_text()
    sets = re.findall(r'^ros2 param set /(?:\w+/)?dob_controller (\w+) (\S+) *(#.*)?$',
                      readme, re.M)
    assert len(sets) >= 5
    v = controller_values(ROOT / 'config' / 'dob_proposed.yaml')
    for name, text, comment in sets:
        candidate = dict(v, **{name: _literal(text)})
        if 'refused' in comment:
            with pytest.raises(ParameterError) as err:
                validate(candidate)
            assert ('gain margin' in str(err.value)) == ('ring' in comment), str(err.value)
        else:
            validate(candidate)
            v = candidate


def _literal(text: str):
    if text in ('true', 'false'):
        return text == 'true'
    try:
        return float(text) if '.' in text else int(text)
    except ValueError:
        return text


def test_a_refused_combination_at_start_up_is_one_line():
    """
    A refused pair at start-up is one line (what ``dob_controller`` prints; exit 2).

    ``--params-file dob_proposed.yaml -p q_cutoff_hz:=249.9``: each value alone passes the
    command-line check, the node's `validate` refuses the pair in its constructor
    (test/integration/test_bad_input.py runs this command line end to end).
    """
    from dob_control.controller.params import TABLE
    from dob_control.ros import command_line
    config = ROOT / 'config' / 'dob_proposed.yaml'
    argv = ['dob_controller', '--ros-args', '--params-file', str(config),
            '-p', 'q_cutoff_hz:=249.9']
    problem, _, _ = command_line.check_command_line(argv, 'dob_controller', '', TABLE)
    assert problem is None
    values = {**DEFAULTS, **yaml.safe_load(config.read_text())['/**']['ros__parameters'],
              'q_cutoff_hz': 249.9}
    with pytest.raises(ParameterError) as refused:
        validate(values)
    lines = f'dob_controller: error: invalid start-up parameters: {refused.value}'.splitlines()
    assert len(lines) == 1, lines
    assert 'q_cutoff_hz = 249.9 Hz' in lines[0] and 'unstable' in lines[0], lines[0]
    assert 'min_gain_margin_db = 6 dB' in lines[0], lines[0]
