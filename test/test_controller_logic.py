"""ROS-free tests of the controller's parameters, reference schedule and sample loop."""
import numpy as np
import pytest

from dob_control.command_integrator import CommandIntegrator
from dob_control.controller_params import DEFAULTS, PARAMS, ParamError, validate
from dob_control.nominal_models import Proposed, Reduced
from dob_control.reference_schedule import ReferenceSchedule

T_NS = 2_000_000


def test_defaults_validate_and_every_parameter_is_documented():
    cfg = validate({})
    assert cfg.model == Proposed(0.01875)
    assert cfg.period_s == pytest.approx(0.002)
    for p in PARAMS:
        assert p.description
        if p.kind == 'double':
            assert p.unit and p.low is not None and p.high > p.low


@pytest.mark.parametrize('change, words', [
    ({'nominal_model': 'pid'}, ['nominal_model', "'pid'", 'none, full, reduced, proposed']),
    ({'tau_n': 0.0}, ['tau_n = 0 s', '> 0']),
    ({'tau_n': -0.01}, ['tau_n = -0.01', 'out of range']),
    ({'tau_n': float('nan')}, ['tau_n = nan']),
    ({'q_cutoff_hz': 250.0}, ['q_cutoff_hz = 250', 'Nyquist', '250']),
    ({'q_cutoff_hz': 0.0}, ['q_cutoff_hz = 0', '> 0']),
    ({'full_b2': 0.0}, ['full model', 'full_b2=0', 'unstable']),
    ({'full_ki': 0.0}, ['full model', 'full_ki=0', 'unstable']),
    ({'kpn': 0.0}, ['kpn = 0', '> 0']),
    ({'mrn': 0.0}, ['reduced model', 'mrn=0', 'relative degree one']),
    ({'axes': ['x', 'q']}, ['axes', 'x, y, z']),
    ({'axes': ['x', 'x']}, ['axes', 'distinct']),
    ({'enabled': 1}, ['enabled', 'true or false']),
    ({'rate_hz': 0.5}, ['rate_hz', 'out of range']),
])
def test_each_refusal_names_the_value_and_what_is_allowed(change, words):
    with pytest.raises(ParamError) as err:
        validate(change)
    for w in words:
        assert w in str(err.value), (w, str(err.value))


def test_cutoff_limit_follows_the_rate():
    validate({'rate_hz': 1000.0, 'q_cutoff_hz': 400.0})
    with pytest.raises(ParamError):
        validate({'rate_hz': 500.0, 'q_cutoff_hz': 400.0})


def test_axes_and_enabled_give_the_mask():
    assert validate({'axes': ['x', 'z']}).axes_mask.tolist() == [True, False, True]
    assert validate({'enabled': False}).axes_mask.tolist() == [False] * 3


def test_reference_schedule_applies_newest_due_stamp():
    s = ReferenceSchedule(3)
    s.add(2_000_000_000, [1, 0, 0], now_ns=0)
    s.add(1_000_000_000, [0.5, 0, 0], now_ns=0)
    s.add(3_000_000_000, [2, 0, 0], now_ns=0)
    assert s.at(500_000_000).tolist() == [0, 0, 0]
    assert s.at(1_000_000_000).tolist() == [0.5, 0, 0]
    assert s.at(2_500_000_000).tolist() == [1, 0, 0]
    # stamp 0 = now; an older stamp than the one in effect is stale
    assert s.add(0, [7, 0, 0], now_ns=2_600_000_000)
    assert s.at(2_600_000_000).tolist() == [7, 0, 0]
    assert not s.add(1_500_000_000, [9, 0, 0], now_ns=2_600_000_000) and s.stale == 1
    assert s.at(3_000_000_000).tolist() == [2, 0, 0]
    assert not s.add(0, [np.nan, 0, 0], now_ns=0) and s.rejected == 1


def _integrator(**values):
    v = dict(DEFAULTS, **values)
    return CommandIntegrator(validate(v))


def test_each_stamp_answered_once_and_integration_from_measured_pose():
    ig = _integrator(nominal_model='none')
    p0 = np.array([0.8, 0.1, 0.9])
    assert ig.on_velocity(0, [0, 0, 0]) is None               # no pose yet
    ig.on_pose(p0, [0, 0, 0, 2.0])
    assert ig.on_velocity(0, [0, 0, 0]) is None               # no reference yet
    ig.add_reference(0, [0.05, 0, 0])
    a = ig.on_velocity(0, [0, 0, 0])
    assert a is not None and a.stamp_ns == 0
    np.testing.assert_allclose(a.position, p0 + [0.05 * 0.002, 0, 0])
    np.testing.assert_allclose(a.orientation, [0, 0, 0, 1])
    assert ig.on_velocity(0, [0, 0, 0]) is None                # repeat of the resting state
    assert ig.counts['repeated'] == 1
    b = ig.on_velocity(T_NS, [0.05, 0, 0])
    np.testing.assert_allclose(b.position, p0 + [2 * 0.05 * 0.002, 0, 0])
    assert ig.on_velocity(T_NS // 2, [0, 0, 0]) is None and ig.counts['older'] == 1


def _run(ig, n, plant_state, dist=0.01, start=0):
    """First-order robot v+ = a v + (1 - a)(vi - dist) in the loop; returns the answers."""
    a_ = np.exp(-0.002 / 0.02)
    out = []
    for k in range(start, start + n):
        ans = ig.on_velocity(k * T_NS, plant_state['v'].copy())
        plant_state['v'] = a_ * plant_state['v'] + (1 - a_) * (ans.vi - dist)
        out.append(ans)
    return out


@pytest.mark.parametrize('new', [
    dict(nominal_model='reduced', kpn=100.0, kin=400.0, mrn=2.5, brn=20.0),
    dict(nominal_model='proposed', tau_n=0.03),
    dict(nominal_model='none'),
    dict(q_cutoff_hz=7.5),
    dict(axes=['y']),
    dict(enabled=False),
])
def test_changes_are_bumpless(new):
    ig = _integrator(nominal_model='proposed', tau_n=0.05, q_cutoff_hz=7.5)
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
    ig.add_reference(0, [0.0393, 0, 0])
    state = {'v': np.zeros(3)}
    before = _run(ig, 1500, state)
    ig.apply_config(validate(dict(ig.config.values, **new)))
    after = _run(ig, 20, state, start=1500)
    jump = np.abs(after[0].vi - before[-1].vi).max()
    steady = np.abs(before[-1].vi - before[-2].vi).max()
    assert jump <= 0.05 * 0.0393 and jump < 10 * steady + 1e-6, (jump, steady)


def test_nonfinite_measurement_holds_position_and_resets():
    ig = _integrator()
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
    ig.add_reference(0, [0.04, 0, 0])
    a = ig.on_velocity(0, [0, 0, 0])
    b = ig.on_velocity(T_NS, [np.nan, 0, 0])
    np.testing.assert_array_equal(b.position, a.position)
    assert b.vi.tolist() == [0, 0, 0] and ig.counts['nonfinite'] == 1
    c = ig.on_velocity(2 * T_NS, [0, 0, 0])
    assert np.all(np.isfinite(c.position))


def test_fault_commands_measured_position_then_restarts_from_it():
    ig = _integrator()
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
    ig.add_reference(0, [0.04, 0, 0])
    state = {'v': np.zeros(3)}
    _run(ig, 50, state)
    ig.set_fault(True)
    ig.on_pose([0.81, 0, 0.9], [0, 0, 0, 1])
    a = ig.on_velocity(50 * T_NS, [0, 0, 0])
    np.testing.assert_allclose(a.position, [0.81, 0, 0.9])
    assert a.d_hat.tolist() == [0, 0, 0]
    ig.set_fault(False)
    b = ig.on_velocity(51 * T_NS, [0, 0, 0])
    np.testing.assert_allclose(b.position, [0.81 + 0.04 * 0.002, 0, 0.9])


def test_hold_resets_and_continues_from_the_last_command():
    ig = _integrator()
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
    ig.add_reference(0, [0.04, 0, 0])
    state = {'v': np.zeros(3)}
    last = _run(ig, 50, state)[-1]
    ig.hold()
    assert ig.holding
    a = ig.on_velocity(60 * T_NS, [0, 0, 0])
    assert not ig.holding and ig.counts['holds'] == 1 and ig.counts['gaps'] == 1
    np.testing.assert_allclose(a.position, last.position + a.vi * 0.002)


def test_clamps():
    ig = _integrator(d_limit=0.01, max_command_speed=0.05, nominal_model='proposed')
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
    ig.add_reference(0, [0.2, 0, 0])
    a = ig.on_velocity(0, [0, 0, 0])
    assert abs(a.vi[0]) <= 0.05 + 1e-12 and ig.counts['vi_clamped'] == 1
    for k in range(1, 200):
        a = ig.on_velocity(k * T_NS, [-1.0, 0, 0])      # a huge disturbance
        assert np.all(np.abs(a.d_hat) <= 0.01 + 1e-12)
    assert ig.counts['d_clamped'] > 0


def test_reduced_paper_figures_and_switch_values():
    cfg = validate({'nominal_model': 'reduced', 'kpn': 100.0, 'kin': 400.0, 'mrn': 2.5,
                    'brn': 20.0})
    assert cfg.model == Reduced(100.0, 400.0, 2.5, 20.0)
    assert cfg.model.tau_n() == pytest.approx(0.05)


@pytest.mark.parametrize('name', ['dob_proposed', 'dob_proposed_analysis', 'dob_reduced',
                                  'dob_none', 'dob_full'])
def test_parameter_files_validate(name):
    import yaml
    from pathlib import Path
    path = Path(__file__).resolve().parents[1] / 'config' / f'{name}.yaml'
    values = yaml.safe_load(path.read_text())['dob_controller']['ros__parameters']
    cfg = validate(values)
    assert cfg.values['nominal_model'] == name.split('_')[1]
    if 'axes' in values:
        assert values['axes'] == ['x', 'y', 'z']        # not [x, True, z]


def test_older_stamps_while_holding_start_a_new_session():
    ig = _integrator()
    ig.on_pose([0.8, 0, 0.9], [0, 0, 0, 1])
    ig.add_reference(0, [0.04, 0, 0])
    state = {'v': np.zeros(3)}
    _run(ig, 50, state)
    assert ig.on_velocity(0, [0, 0, 0]) is None        # older, not holding: ignored
    ig.hold()
    assert ig.on_velocity(0, [0, 0, 0]) is None        # restarted: waits for a fresh pose
    ig.on_pose([0.7, 0, 0.9], [0, 0, 0, 1])            # e.g. the emulator was restarted
    a = ig.on_velocity(0, [0, 0, 0])
    np.testing.assert_allclose(a.position, [0.7 + 0.04 * 0.002, 0, 0.9])
    assert ig.counts['restarts'] == 1 and not ig.holding
